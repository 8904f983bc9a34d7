"""API schemas (request and response bodies), apart from the SQL models.

The truck upload's wire format is ``domain.upload`` (shared with the edge agent).
"""

"""Domain vocabulary shared by the edge agent and the server.

One place for each domain list (treatment segment kinds, applicator reasons,
quality flags) and for the default friction threshold. Both sides import from
here; neither imports the other.
"""

"""Alerts: triggers raise them, webhooks and e-mail carry them, a worker delivers them.

``triggers`` (what raises an alert), ``store`` (raise once, queue deliveries), ``send``
(signed webhook POSTs, SMTP), ``worker`` (the delivery loop with back-off), ``admin``
(webhooks, subscriptions, the delivery log). Kept import-free here so that map refresh
can import ``triggers`` without a cycle.
"""

"""Domain logic of the server; routers call these, these talk to the database."""

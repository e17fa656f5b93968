"""TaPA gateway: the client API over Zenoh and HTTP, history in SQLite, the `tapa` CLI."""

"""``frictionmap``: the server's command line (serve, database, demo)."""

from __future__ import annotations

import typer
from rich.console import Console

from server.settings import Settings, get_settings

app = typer.Typer(help="Fleet server for snowplow friction mapping.", no_args_is_help=True)
db_app = typer.Typer(help="Database: embedded cluster and migrations.", no_args_is_help=True)
app.add_typer(db_app, name="db")
console = Console(stderr=True)


def _ensure_database(settings: Settings) -> str:
    """Start the embedded cluster when no DATABASE_URL is set; return the URL to use."""
    from server.localdb import LocalCluster, LocalDatabaseError

    if settings.database_url:
        return settings.resolved_database_url()
    cluster = LocalCluster(settings.data_dir / "postgres", port=settings.local_db_port)
    try:
        with console.status("starting the embedded PostGIS cluster"):
            cluster.start()
            cluster.create_database("frictionmap")
    except LocalDatabaseError as exc:
        console.print(f"[red]error:[/red] {exc}")
        raise typer.Exit(1) from exc
    console.print(f"embedded PostGIS at {cluster.url('frictionmap')} (data in {cluster.data_dir})")
    return cluster.url("frictionmap")


@db_app.command("start")
def db_start() -> None:
    """Start the embedded PostGIS cluster (no-op with DATABASE_URL)."""
    _ensure_database(get_settings())


@db_app.command("stop")
def db_stop() -> None:
    """Stop the embedded PostGIS cluster."""
    from server.localdb import LocalCluster

    settings = get_settings()
    LocalCluster(settings.data_dir / "postgres", port=settings.local_db_port).stop()


@db_app.command("upgrade")
def db_upgrade(revision: str = typer.Argument("head")) -> None:
    """Migrate the database up to REVISION (default: head)."""
    from server.migrate import upgrade

    upgrade(_ensure_database(get_settings()), revision)


@db_app.command("downgrade")
def db_downgrade(revision: str = typer.Argument(..., help="target revision, e.g. base")) -> None:
    """Migrate the database down to REVISION."""
    from server.migrate import downgrade

    downgrade(_ensure_database(get_settings()), revision)


@app.command()
def serve(
    host: str | None = typer.Option(None, help="interface to bind (default from settings)"),
    port: int | None = typer.Option(None, help="TCP port (default from settings)"),
    migrate: bool = typer.Option(True, help="apply migrations before serving"),
) -> None:
    """Serve the API (and web pages) with uvicorn."""
    import uvicorn

    from server.app import create_app
    from server.migrate import upgrade

    settings = get_settings()
    url = _ensure_database(settings)
    if migrate:
        upgrade(url)
    settings = settings.model_copy(update={"database_url": url})
    bind_host, bind_port = host or settings.host, port or settings.port
    console.print(f"serving on http://{bind_host}:{bind_port}/  (API docs at /docs)")
    uvicorn.run(create_app(settings), host=bind_host, port=bind_port, log_level="info")


@app.command()
def demo(
    host: str | None = typer.Option(None, help="interface to bind"),
    port: int | None = typer.Option(None, help="TCP port"),
) -> None:
    """Run the demo: embedded PostGIS, migrations, and the API server."""
    serve(host=host, port=port, migrate=True)


def main() -> None:
    app()


if __name__ == "__main__":
    main()

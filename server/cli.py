"""``frictionmap``: the server's command line (serve, database, demo)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

import typer
from rich.console import Console

if TYPE_CHECKING:
    from pydantic import BaseModel
    from sqlalchemy.orm import Session

    from server.settings import Settings

M = TypeVar("M", bound="BaseModel")
R = TypeVar("R")

app = typer.Typer(help="Fleet server for snowplow friction mapping.", no_args_is_help=True)
db_app = typer.Typer(help="Database: embedded cluster and migrations.", no_args_is_help=True)
app.add_typer(db_app, name="db")
user_app = typer.Typer(help="User accounts.", no_args_is_help=True)
app.add_typer(user_app, name="user")
truck_app = typer.Typer(help="Trucks and their upload tokens.", no_args_is_help=True)
app.add_typer(truck_app, name="truck")
console = Console(stderr=True)


def get_settings() -> Settings:
    """The one settings object, loaded when a command runs (``--help`` stays fast)."""
    from server.settings import get_settings as load

    return load()


def _ensure_database(settings: Settings) -> str:
    """Start the embedded cluster when no DATABASE_URL is set; return the URL to use."""
    from sqlalchemy.engine import make_url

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
    url = cluster.url("frictionmap")
    shown = make_url(url).render_as_string(hide_password=True)
    console.print(f"embedded PostGIS at {shown} (data in {cluster.data_dir})")
    return url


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


@db_app.command("drop-month")
def db_drop_month(
    month: str = typer.Argument(..., help="YYYY-MM: the month of observations to drop"),
) -> None:
    """Drop one month of observations (detached concurrently: uploads keep flowing)."""
    import re

    from server.db import make_engine
    from server.services.partitions import drop_month

    match = re.fullmatch(r"(\d{4})-(\d{2})", month)
    if not match or not 1 <= int(match[2]) <= 12:
        console.print(f"[red]error:[/red] month {month!r} is not YYYY-MM")
        raise typer.Exit(2)
    engine = make_engine(_ensure_database(get_settings()), pool_size=1)
    try:
        dropped = drop_month(engine, int(match[1]), int(match[2]))
    finally:
        engine.dispose()
    console.print(f"dropped {month}" if dropped else f"no observations partition for {month}")


def _migrated_session(settings: Settings) -> Session:
    from server.db import make_engine, make_session_factory
    from server.migrate import upgrade

    url = _ensure_database(settings)
    upgrade(url)
    return make_session_factory(make_engine(url, pool_size=1))()


def _validated(model: type[M], data: dict[str, Any]) -> M:
    """``model`` built from command-line values; exit 2 naming each bad field."""
    from pydantic import ValidationError

    try:
        return model.model_validate(data)
    except ValidationError as exc:
        for err in exc.errors(include_url=False):
            console.print(f"[red]error:[/red] {'.'.join(map(str, err['loc']))}: {err['msg']}")
        raise typer.Exit(2) from None


def _call_service(service: Callable[[Session, M], R], data: M) -> R:
    """Run a service on the migrated database; exit 1 with its message on a domain error."""
    from server.errors import DomainError

    session = _migrated_session(get_settings())
    try:
        return service(session, data)
    except DomainError as exc:
        console.print(f"[red]error:[/red] {exc.detail}")
        raise typer.Exit(1) from None
    finally:
        session.close()


@user_app.command("create-admin")
def user_create_admin(
    username: str = typer.Option("admin", help="log-in name"),
    password: str = typer.Option(
        ..., prompt=True, hide_input=True, confirmation_prompt=True, help="at least 8 characters"
    ),
) -> None:
    """Create an admin account (the first one, or another)."""
    from server.models import Role
    from server.schemas.users import UserCreate
    from server.services.users import create_user

    data = _validated(UserCreate, {"username": username, "password": password, "role": Role.ADMIN})
    user = _call_service(create_user, data)
    console.print(f"admin {user.username!r} created (id {user.id})")


@truck_app.command("create")
def truck_create(
    name: str = typer.Argument(..., help="the truck's name, e.g. plow-12"),
    wheel_to_applicator_m: float = typer.Option(
        ..., help="distance from the friction wheel back to the applicator, metres"
    ),
    applicator_kind: str = typer.Option("zero_velocity", help="zero_velocity or conventional"),
) -> None:
    """Create a truck and print its upload token (shown this once; only its hash is kept)."""
    from server.schemas.trucks import TruckCreate
    from server.services.trucks import create_truck

    data = _validated(
        TruckCreate,
        {
            "name": name,
            "wheel_to_applicator_m": wheel_to_applicator_m,
            "applicator_kind": applicator_kind,
        },
    )
    created = _call_service(create_truck, data)
    console.print(f"truck {created.name!r} created (id {created.id}); its token (shown once):")
    typer.echo(created.token)


@app.command()
def openapi() -> None:
    """Print the OpenAPI document (``frictionmap openapi > docs/openapi.json``)."""
    from server.app import create_app
    from server.openapi import render

    settings = get_settings()
    if not settings.database_url:  # the document needs no database; don't start one
        settings = settings.model_copy(update={"database_url": "postgresql+psycopg://unused@/x"})
    typer.echo(render(create_app(settings)), nl=False)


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
    trucks: int = typer.Option(4, min=1, max=4, help="how many simulated trucks"),
    duration_s: float | None = typer.Option(None, help="stop after this many seconds"),
    screen_port: int = typer.Option(8470, help="first truck's cab-screen port (then +1, +2…)"),
    server_url: str | None = typer.Option(
        None, help="drive the trucks against this running server instead of starting one"
    ),
) -> None:
    """Run the demo: embedded PostGIS, the server and a fleet of simulated trucks."""
    from server.demo.run import DemoOptions, run_demo

    settings = get_settings()
    opts = DemoOptions(
        database_url=_ensure_database(settings),
        work_dir=settings.data_dir / "demo",
        host=host or settings.host,
        port=port or settings.port,
        trucks=trucks,
        duration_s=duration_s,
        screen_port_base=screen_port,
        server_url=server_url,
    )
    try:
        run_demo(opts, console)
    except RuntimeError as exc:
        console.print(f"[red]error:[/red] {exc}")
        raise typer.Exit(1) from exc
    finally:
        if not settings.database_url:  # the demo started the embedded cluster: stop it too
            from server.localdb import LocalCluster

            LocalCluster(settings.data_dir / "postgres", port=settings.local_db_port).stop()


def main() -> None:
    app()


if __name__ == "__main__":
    main()

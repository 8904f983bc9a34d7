"""``edge-agent``: the truck's command line.

Each command lives in its own module under ``edge_agent.commands`` and registers
itself on ``app`` here, so the command list below is the table of contents.
"""

from __future__ import annotations

import typer

app = typer.Typer(
    help="Snowplow edge agent: friction estimation, applicator control, recording, upload.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)


@app.callback()
def _main() -> None:
    """Snowplow edge agent: friction estimation, applicator control, recording, upload."""
    # a callback keeps `edge-agent CMD` a command group even while only one is registered


def _register() -> None:
    # one line per command module; each defines register(app)
    from edge_agent.commands import (
        build_kernels,
        calibrate,
        coverage,
        plot,
        replay,
        run,
        simulate,
        validate,
    )

    coverage.register(app)
    replay.register(app)
    calibrate.register(app)
    validate.register(app)
    run.register(app)
    simulate.register(app)
    plot.register(app)
    build_kernels.register(app)


def main() -> None:
    _register()
    app()


if __name__ == "__main__":
    main()

"""CLI command ``haltnav serve-policy``: the reference ``/eval_vln`` policy server."""

from __future__ import annotations

from typing import Any

import click


@click.command("serve-policy")
@click.option("--host", default="127.0.0.1", show_default=True, help="Interface to bind.")
@click.option("--port", type=int, default=5801, show_default=True, help="TCP port (0: any free).")
@click.option("--seed", type=int, default=None, help="Seed of the noise model.")
@click.option("--wrong-turn-p", type=float, default=0.0, show_default=True)
@click.option("--drift-deg", type=float, default=0.0, show_default=True)
@click.option("--early-stop-p", type=float, default=0.0, show_default=True)
@click.option(
    "--max-image-pixels",
    type=int,
    default=None,
    help="Largest image (width x height, read from its header) decoded; larger ones get 413 "
    "[default: 2048 x 2048].",
)
@click.option(
    "--request-timeout",
    type=float,
    default=None,
    help="Seconds a connection has to send a whole request, also the idle timeout [default: 10].",
)
@click.option(
    "--max-connections",
    type=int,
    default=None,
    help="Connections served at once; more get 503 with Retry-After [default: 32].",
)
@click.option(
    "--max-target-m",
    type=float,
    default=None,
    help="Farthest snippet target from the robot accepted; the built-in policy's local grid "
    "grows with it [default: 100].",
)
def serve_policy_cmd(
    host: str,
    port: int,
    seed: int | None,
    wrong_turn_p: float,
    drift_deg: float,
    early_stop_p: float,
    max_image_pixels: int | None,
    request_timeout: float | None,
    max_connections: int | None,
    max_target_m: float | None,
) -> None:
    """Serve the built-in policy over POST /eval_vln until Ctrl-C."""
    from haltnav_agent.errors import HaltnavError
    from haltnav_agent.executor.policies.builtin import BuiltinPolicy, NoiseModel
    from haltnav_agent.executor.policies.http_server import PolicyServer, ServerLimits

    try:
        noise = NoiseModel(wrong_turn_p, drift_deg, early_stop_p, seed)
        given: dict[str, Any] = {
            "max_image_pixels": max_image_pixels,
            "request_timeout_s": request_timeout,
            "max_connections": max_connections,
            "max_target_m": max_target_m,
        }
        limits = ServerLimits(**{k: v for k, v in given.items() if v is not None})
        server = PolicyServer(
            lambda: BuiltinPolicy(noise=noise, seed=seed), host=host, port=port, limits=limits
        )
        server.bind()
    except HaltnavError as e:
        raise click.UsageError(e.message) from None
    except OSError as e:
        raise click.ClickException(f"cannot serve on {host}:{port}: {e}") from None
    click.echo(
        f"serving the built-in policy on {server.url}/eval_vln (GET /health); Ctrl-C stops",
        err=True,
    )
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        click.echo("stopped", err=True)


def register(cli: click.Group) -> None:
    """Add this module's commands to the haltnav group."""
    cli.add_command(serve_policy_cmd)

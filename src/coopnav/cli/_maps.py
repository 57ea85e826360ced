"""``coopnav map``: inspect, plot, continue, synthesize and grid magnetic anomaly maps."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from coopnav.cli._app import (
    Command,
    app,
    flag,
    output_path,
    print_json,
    print_table,
    typer_app,
    user_errors,
)
from coopnav.errors import CoopnavError

map_app = typer_app(help="Magnetic anomaly maps: inspect, plot, continue, synthesize, grid.")
app.add_typer(map_app, name="map")


PathArg = Annotated[Path | None, typer.Argument(
    help="Map file or MagNav CSV folder; omitted: the synthetic default map.")]
FormatOpt = Annotated[str | None, typer.Option("--format", help="Force the file format.")]
AltitudeOpt = Annotated[float | None, typer.Option(
    "--altitude-m", help="Grid altitude above ground (m) when the file gives none.")]


@map_app.command("info", cls=Command)
@user_errors
def map_info(
    path: PathArg = None,
    as_json: Annotated[bool, flag("--json", help="Print JSON.")] = False,
    file_format: FormatOpt = None,
) -> None:
    """Size, spacing, altitude, value statistics and provenance of a map."""
    from coopnav.maps import default_map, read_grid

    stats = default_map().stats() if path is None else read_grid(path, file_format).stats()
    (print_json if as_json else print_table)(stats)


#: File name of ``coopnav map show`` (in the folder that --out names, or here).
MAP_PNG = "map.png"


@map_app.command("show", cls=Command)
@user_errors
def map_show(
    path: PathArg = None,
    out: Annotated[Path, typer.Option(
        "--out", help="PNG file to write, or a folder to write map.png into.")] = Path(
        MAP_PNG),
    file_format: FormatOpt = None,
    altitude_m: AltitudeOpt = None,
) -> None:
    """Plot a map in km with a colour bar in nT."""
    from coopnav.maps import default_map, load_map
    from coopnav.plots import plot_map, save_figure

    out = output_path(out / MAP_PNG if out.is_dir() else out, (".png",))
    magnetic_map = default_map() if path is None else load_map(path, file_format,
                                                               altitude_m=altitude_m)
    save_figure(plot_map(magnetic_map), out)
    typer.echo(f"wrote {out} ({magnetic_map.nx} x {magnetic_map.ny} nodes, "
               f"{magnetic_map.dx_m:g} m spacing, {magnetic_map.altitude_m:g} m altitude)")


@map_app.command("upward", cls=Command)
@user_errors
def map_upward(
    path: Annotated[Path, typer.Argument(help="Map file to continue.")],
    out: Annotated[Path, typer.Argument(help="netCDF file to write.")],
    by: Annotated[float | None, typer.Option("--by", help="Height step (m).")] = None,
    to: Annotated[float | None, typer.Option("--to", help="Target altitude (m).")] = None,
    pad: Annotated[str, typer.Option("--pad", help="none, zero, edge or reflect.")] = "reflect",
    fill: Annotated[bool, flag("--fill", help="Fill NaN holes first.")] = False,
    file_format: FormatOpt = None,
    altitude_m: AltitudeOpt = None,
) -> None:
    """Continue a map upward (exp(-|k| dz)), keeping the input's own grid."""
    from coopnav.atomic import write_dataset
    from coopnav.maps import read_grid
    from coopnav.maps._fill import fill_holes
    from coopnav.maps._upward import continuation_height, upward_continue

    out = output_path(out, (".nc",))
    grid = read_grid(path, file_format)
    altitude = grid.altitude_m if altitude_m is None else altitude_m
    if altitude is None:
        raise CoopnavError(f"{path}: the file gives no grid altitude; pass --altitude-m")
    dz = continuation_height(altitude, by, to, where=str(path))
    values = fill_holes(grid.values) if fill else grid.values
    dx, dy = grid.spacing_m
    continued = upward_continue(values, dx, dy, dz, pad, where=str(path))
    history = f"upward continued by {dz:g} m from {altitude:g} m (pad={pad}) by coopnav"
    result = grid.with_values(continued, altitude_m=altitude + dz,
                              attrs={**grid.attrs, "history": history})
    write_dataset(result.to_dataset(), out)
    typer.echo(f"wrote {out}: {grid.values.shape[1]} x {grid.values.shape[0]} nodes at "
               f"{altitude + dz:g} m")


@map_app.command("synth", cls=Command)
@user_errors
def map_synth(
    out: Annotated[Path, typer.Argument(help="netCDF file to write.")],
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    width_km: Annotated[float, typer.Option(help="East extent (km).")] = 300.0,
    height_km: Annotated[float, typer.Option(help="North extent (km).")] = 80.0,
    spacing_m: Annotated[float, typer.Option(help="Grid spacing (m).")] = 200.0,
    std_nt: Annotated[float, typer.Option(help="Field std at 305 m (nT).")] = 200.0,
    altitude_m: Annotated[float, typer.Option(help="Grid altitude (m).")] = 305.0,
    beta: Annotated[float, typer.Option(help="Spectral exponent of k^-beta.")] = 2.6,
    depth_m: Annotated[float, typer.Option(help="Effective source depth h (m).")] = 1700.0,
) -> None:
    """A seeded synthetic crustal anomaly map, P(k) ~ k^-beta exp(-2 k h)."""
    from coopnav.maps import synthetic_map

    out = output_path(out, (".nc",))
    magnetic_map = synthetic_map(seed=seed, width_km=width_km, height_km=height_km,
                                 spacing_m=spacing_m, std_nt=std_nt, altitude_m=altitude_m,
                                 beta=beta, depth_m=depth_m)
    magnetic_map.to_netcdf(out)
    typer.echo(f"wrote {out}: {magnetic_map.nx} x {magnetic_map.ny} nodes, "
               f"std {magnetic_map.stats()['std_nt']:.1f} nT at {altitude_m:g} m")


def _parse_region(text: str) -> tuple[float, float, float, float]:
    try:
        lon0, lon1, lat0, lat1 = (float(v) for v in text.split(","))
    except ValueError:
        raise CoopnavError(f"--region {text!r}: expected LON0,LON1,LAT0,LAT1 in degrees") from None
    return lon0, lon1, lat0, lat1


@map_app.command("grid", cls=Command)
@user_errors
def map_grid(
    survey: Annotated[Path, typer.Argument(help="Survey CSV (lon, lat, height, anomaly).")],
    out: Annotated[Path, typer.Argument(help="netCDF file to write.")],
    region: Annotated[str, typer.Option(help="LON0,LON1,LAT0,LAT1 in degrees.")],
    spacing: Annotated[float, typer.Option(help="Grid spacing (m).")] = 500.0,
    altitude: Annotated[float, typer.Option(help="Grid altitude (m).")] = 305.0,
    max_distance: Annotated[float | None, typer.Option(
        help="Blank nodes farther than this from any survey point (m).")] = None,
    as_json: Annotated[bool, flag("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Grid scattered survey points with equivalent sources; report the hold-out R^2."""
    from coopnav.maps import grid_survey, read_survey

    out = output_path(out, (".nc",))
    result = grid_survey(read_survey(survey), region=_parse_region(region), spacing_m=spacing,
                         altitude_m=altitude, max_distance_m=max_distance,
                         source=str(survey))
    result.map.to_netcdf(out)
    report = {"out": str(out), **result.report()}
    (print_json if as_json else print_table)(report)




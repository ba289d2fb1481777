"""``scpm map SCENARIO --out DIR``: singularity maps of the scenario's mechanism.

Writes ``map.npz`` (the grids, see :class:`scpm.studies.maps.SingularityMap`) and
``map.png`` (one panel per working mode), optionally with the scenario's SC trajectory.
"""

from __future__ import annotations

import math
import time
from pathlib import Path as FilePath

from scpm._files import atomic_write, relocated
from scpm.commands.common import EXIT_OK, check_output_folder, output_path, result_set


def add_parser(commands) -> None:
    cmd = commands.add_parser("map", help="singularity maps (DK/IK loci, conditioning) over the workspace")
    cmd.add_argument("scenario", type=FilePath, help="scenario file (TOML); its mechanism is mapped")
    cmd.add_argument("--out", type=output_path, required=True, help="folder for map.npz and map.png")
    cmd.add_argument("--resolution", type=int, default=400, help="grid points per axis (default 400)")
    cmd.add_argument("--extent", type=float, nargs=4, metavar=("XMIN", "XMAX", "YMIN", "YMAX"), help="grid window [m]")
    cmd.add_argument(
        "--phi", type=float, help="planar pose (3-RRR, 3-RPR): plate angle of the slice [rad] (default: the scenario's start)"
    )
    cmd.add_argument(
        "--volume",
        type=int,
        metavar="N",
        help="planar pose (3-RRR, 3-RPR): also map N plate angles in [-pi, pi) (the (x, y, phi) volume)",
    )
    cmd.add_argument("--trajectory", action="store_true", help="overlay the scenario's SC trajectory and events")
    cmd.set_defaults(run=run)


def _check_options(args, mech) -> tuple[float, float, float, float]:
    """The grid's options against the mechanism, before any point is computed: the window
    [m] (the given one, else the reachable one) and the map's size within the work limits."""
    from scpm.io.fields import MAX_MAGNITUDE
    from scpm.io.limits import check_map_size
    from scpm.pipeline import ScenarioError

    if not 2 <= args.resolution <= 4000:
        raise ScenarioError(f"--resolution: expected 2 to 4000 points per axis, got {args.resolution}")
    if mech.n not in (2, 3):
        raise ScenarioError(f"mechanism.kind: maps need 2 or 3 output coordinates, got {mech.n}")
    for option, values in (("--extent", args.extent), ("--phi", None if args.phi is None else [args.phi])):
        if values is not None and not all(math.isfinite(v) and abs(v) <= MAX_MAGNITUDE for v in values):
            raise ScenarioError(f"{option}: expected finite numbers of magnitude at most {MAX_MAGNITUDE:g}, got {values}")
    if args.extent is not None and not (args.extent[0] < args.extent[1] and args.extent[2] < args.extent[3]):
        raise ScenarioError(f"--extent: expected XMIN < XMAX and YMIN < YMAX, got {args.extent}")
    if mech.n == 2 and (args.phi is not None or args.volume):
        raise ScenarioError("--phi: only for mechanisms with an orientation coordinate (3-RRR, 3-RPR)")
    if args.volume is not None and not 2 <= args.volume <= 720:
        raise ScenarioError(f"--volume: expected 2 to 720 plate angles, got {args.volume}")
    check_map_size(mech, args.resolution, 1 + (args.volume or 0))
    return args.extent


def _mechanism_alone(scenario_file: FilePath):
    """The scenario file's mechanism, built from its [mechanism] table alone (no start
    state, which costs a compiled program), or None where that fails: the whole file's
    load then reports what is wrong, in its own order."""
    import tomllib

    from scpm.io.fields import section_table
    from scpm.io.scenario import MECHANISM_KINDS, build_section
    from scpm.pipeline import ScenarioError

    try:
        data = tomllib.loads(FilePath(scenario_file).read_text(encoding="utf-8"))
        return build_section("mechanism", section_table(data, "mechanism"), MECHANISM_KINDS)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, ScenarioError):
        return None


def run(args) -> int:
    import numpy as np

    from scpm.io.results import output_units, refuse_non_finite
    from scpm.io.scenario import load_scenario
    from scpm.pipeline import run_scenario
    from scpm.studies.maps import reachable_extent, singularity_map, trajectory_working_modes

    out = check_output_folder(args.out)
    early = _mechanism_alone(args.scenario)
    if early is not None:
        _check_options(args, early)  # an oversized map is refused before the start state is computed
    scenario = load_scenario(args.scenario)
    mech = scenario.mechanism
    xmin, xmax, ymin, ymax = _check_options(args, mech) or reachable_extent(mech)
    xs = np.linspace(xmin, xmax, args.resolution)
    ys = np.linspace(ymin, ymax, args.resolution)
    start_pose = np.asarray(scenario.path.point(scenario.q0[0]))
    fixed = start_pose.copy()
    if mech.n == 3 and args.phi is not None:
        fixed[2] = args.phi

    started = time.perf_counter()
    smap = singularity_map(mech, (xs, ys), free=(0, 1), fixed=fixed)
    volume = None
    if args.volume:
        phis = np.linspace(-np.pi, np.pi, args.volume, endpoint=False)
        volume = singularity_map(mech, (xs, ys, phis), free=(0, 1, 2), fixed=fixed)
    elapsed = time.perf_counter() - started

    result = None
    if args.trajectory:
        result = run_scenario(scenario)
    arrays = smap.to_npz_dict()
    if volume is not None:
        arrays.update({f"volume_{k}": v for k, v in volume.to_npz_dict().items()})
    if result is not None:
        arrays["trajectory_x"] = result["x"]
    # NaN marks the points out of reach (documented); anywhere else it would be a silent failure.
    for name, values in arrays.items():
        reachable = arrays["volume_reachable" if name.startswith("volume_") else "reachable"]
        refuse_non_finite(name, values, where=reachable if np.ndim(values) >= reachable.ndim > 0 else None)

    from scpm.plotting.maps import map_figure

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    where = ""
    if mech.n == 3:  # the slice's third coordinate: a plate angle [rad] (3-RRR, 3-RPR) or a height [m] (Delta)
        unit = output_units(mech, fixed)[2]
        where = f" at {'phi' if unit == 'rad' else 'z'} = {fixed[2]:.4g} {unit}"
    with result_set(out) as folder:
        npz = atomic_write(folder / "map.npz", write)
        png = map_figure(
            smap,
            folder / "map.png",
            trajectory=None if result is None else result["x"][:, :2],
            events=None if result is None else result.events,
            trajectory_modes=None if result is None else trajectory_working_modes(mech, result["x"], result["theta_a"]),
            trajectory_times=None if result is None else result.t,
            title=f"{scenario.name}: {mech.kind} singularity map{where}",
        )
    npz, png = relocated({"npz": npz, "png": png}, folder, out).values()
    print(
        f"{len(smap.working_modes)} working modes x {args.resolution}^2 points in {elapsed:.2f} s; "
        f"reachable {100 * smap['reachable'].mean():.1f} % of the window"
    )
    print(f"wrote {npz}, {png}")
    return EXIT_OK

"""Mutation check: put known bugs into a copy of the tree one at a time and see the tests
catch each (``make mutants``; not part of ``make test``).

Every mutation is a deliberate, plausible bug: an id, what it breaks, the file, the exact
text it replaces and the text it puts there, and the tests that should catch it. The
tree is copied to a temporary directory first (the files git knows about plus untracked
ones that are not ignored, so uncommitted work is checked as it is); the real tree is
never written to, also not on Ctrl-C. The copy gets its own native cache
(``HALFPIPE_CACHE_DIR``), seeded from yours, so that a mutated C source (which has a
new cache key) is built there and never lands in your cache.

A mutation *survives* when its tests pass with it in place. The script prints every
survivor and exits 1 if there is one, or if a mutation's old text is no longer in its
file exactly once (the code moved: update the mutation). First it runs the union of
the selected tests on the unmutated copy: a test that fails anyway would "catch"
everything.

Add a mutation with every new piece of physics (its new model terms), with the tests
that are meant to catch it.

Usage::

    python tools/mutants.py                 # all mutations
    python tools/mutants.py --only M2,M7    # some
    python tools/mutants.py --list          # the table, nothing run
    python tools/mutants.py --keep          # leave the temporary copy for a look
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: Seconds one mutation's tests may take; a mutation that hangs them counts as caught.
TIMEOUT = 1200


@dataclass(frozen=True)
class Mutation:
    id: str
    description: str
    file: str                 # relative to the root
    old: str                  # exact text, present exactly once
    new: str
    tests: tuple[str, ...]    # pytest arguments: files or node ids


FORWARD = "tests/forward/test_forward_physics.py"
SNOW = "tests/forward/test_real_snow.py"
ORACLES = "tests/forward/test_oracles_more.py"
DIRECT_SNOW = "tests/design/test_direct_snow.py"
QUADRATURE = "tests/forward/test_quadrature.py"
RUN = "tests/forward/test_run.py"
CLOSED_FORMS = "tests/forward/test_closed_forms.py"
VARIATIONAL = "tests/design/test_variational.py"
ENERGY_BOOK = (f"{CLOSED_FORMS}::"
               "test_the_energy_book_predicts_the_apex_of_a_pumped_ride_to_a_slanted_lip")

MUTATIONS: tuple[Mutation, ...] = (
    Mutation(
        "M1", "a sign in the emitted normal force of the exact model (the h_sigma sigma'' "
        "term of lambda), in the generated C",
        "generated/forward.c",
        "const double w3 = g*cos(theta) + h_s*w2 + w1*(h_ss + kappa*w0);",
        "const double w3 = g*cos(theta) - h_s*w2 + w1*(h_ss + kappa*w0);",
        (FORWARD,)),
    Mutation(
        "M2", "the summary's air height (of sweeps and single rides) with g = 9.81 "
        "written in, not the row's g",
        "halfpipe_cli/forward/summary.py",
        '"air_height": apex_above(com_y, vy, g, lip_height, incline),',
        '"air_height": apex_above(com_y, vy, 9.81, lip_height, incline),',
        ("tests/forward/test_sweep_rider_parameters.py", "tests/forward/test_perf_sweep.py")),
    Mutation(
        "M3a", "the pumping work rate (lambda/m) h_sigma sigma' of the exact model halved, "
        "in the generated C (the emitted power the native ride integrates)",
        "generated/forward.c",
        "out[2] = ds_dt*h_s*w3;",
        "out[2] = 0.5*ds_dt*h_s*w3;",
        (FORWARD,)),
    Mutation(
        "M3b", "h_sigma by the chain rule with cos(theta) for sin(theta), in the generated C",
        "generated/forward.c",
        "out[0] = h_s_partial + h_y*w0;",
        "out[0] = h_s_partial + h_y*cos(theta);",
        (FORWARD,)),
    Mutation(
        "M4a", "the native driver's in-step loss-of-contact search switched off (after "
        "leave_event() sets it up; the scipy path's search keeps it)",
        "halfpipe_cli/native/csrc/ride.c",
        "leave_event(&events[HP_EVENT_LEAVE], opt->stop_on_leave);",
        "leave_event(&events[HP_EVENT_LEAVE], opt->stop_on_leave);\n"
        "    events[HP_EVENT_LEAVE].inside = 0;",
        (f"{FORWARD}::test_a_brief_loss_of_contact_inside_one_step_is_found",
         f"{FORWARD}::test_losses_of_contact_the_step_ends_do_not_show")),
    Mutation(
        "M4b", "the native in-step loss-of-contact search starts one interior point late",
        "halfpipe_cli/native/csrc/dop853.c",
        "for (j = 1; j <= m + 1; j++) {",
        "for (j = 2; j <= m + 1; j++) {",
        ("tests/forward/test_dop853_inside.py", "tests/forward/test_dop853.py")),
    Mutation(
        "M4c", "the scipy path's in-step loss-of-contact search (hp_ride_leave_inside, "
        "in C) skips the last step",
        "halfpipe_cli/native/csrc/ride.c",
        "for (j = 1; j < n && !found; j++) {",
        "for (j = 1; j < n - 1 && !found; j++) {",
        (f"{FORWARD}::test_a_brief_loss_of_contact_inside_one_step_is_found",
         f"{FORWARD}::test_losses_of_contact_the_step_ends_do_not_show")),
    Mutation(
        "M5a", "the loss-of-contact tolerance a million times too loose (1e-3 g)",
        "halfpipe_cli/native/csrc/ride.c",
        "const double hp_ride_leave_tolerance = 1e-9;",
        "const double hp_ride_leave_tolerance = 1e-3;",
        (f"{FORWARD}::test_a_brief_loss_of_contact_inside_one_step_is_found",
         f"{FORWARD}::test_no_ride_reaches_the_lip_through_a_loss_of_contact",
         f"{FORWARD}::test_losses_of_contact_the_step_ends_do_not_show")),
    Mutation(
        "M5b", "the in-step search looks only where the load is below 1 g, not 2 g",
        "halfpipe_cli/native/csrc/ride.c",
        "const double hp_ride_leave_samples_below = 2.0;",
        "const double hp_ride_leave_samples_below = 1.0;",
        (f"{FORWARD}::test_a_brief_loss_of_contact_inside_one_step_is_found",
         f"{FORWARD}::test_losses_of_contact_the_step_ends_do_not_show")),
    Mutation(
        "M6", "the direct optimiser's inner model of the normal load loses a sign (the "
        "h_sigma sigma'' term of lambda in the emitted arc_length_state)",
        "generated/arclength.c",
        "out[2] = g*cos(theta) + h_s*w4 + w3*(h_ss + kappa*w1);",
        "out[2] = g*cos(theta) - h_s*w4 + w3*(h_ss + kappa*w1);",
        ("tests/design/test_optimise.py",)),
    Mutation(
        "M7", "the paper-lever warning can never fire (its threshold set to 0)",
        "halfpipe_cli/forward/simulation.py",
        "PAPER_LEVER_WARNING = 0.05",
        "PAPER_LEVER_WARNING = 0.0",
        ("tests/forward/test_paper_warnings.py",)),
    Mutation(
        "S1", "real snow: the friction term of sigma'' with the wrong sign (it pushes the "
        "rider up the wall), in the generated C",
        "generated/forward.c",
        "- w15*w7 - w9*sin(theta))/w8;",
        "+ w15*w7 - w9*sin(theta))/w8;",
        (f"{SNOW}::test_circle_exit_speed_matches_the_integrating_factor",
         f"{SNOW}::test_energy_books_balance_with_every_term")),
    Mutation(
        "S2a", "real snow: the drag per mass without the factor 1/2 (rho C_dA / m)",
        "halfpipe_cli/forward/ride.py",
        "return self.air_density * self.drag_area / (2 * mass)",
        "return self.air_density * self.drag_area / mass",
        (f"{SNOW}::test_circle_exit_speed_matches_the_integrating_factor",
         f"{SNOW}::test_vertical_flight_with_quadratic_drag_reaches_the_log_apex")),
    Mutation(
        "S2b", "real snow: half the drag in the flight after the lip",
        "halfpipe_cli/native/csrc/ride.c",
        "par[1] = c->ride->drag;",
        "par[1] = 0.5 * c->ride->drag;",
        (f"{SNOW}::test_vertical_flight_with_quadratic_drag_reaches_the_log_apex",)),
    Mutation(
        "S3a", "real snow: the cross-section's gravity g sin(beta) for g cos(beta), in the "
        "generated C",
        "generated/forward.c",
        "const double w9 = g*cos(beta);",
        "const double w9 = g*sin(beta);",
        (f"{SNOW}::test_frictionless_incline_decouples",
         f"{SNOW}::test_circle_exit_speed_matches_the_integrating_factor")),
    Mutation(
        "S3b", "real snow: gravity along the pipe g cos(beta) for g sin(beta), in the "
        "generated C",
        "generated/forward.c",
        "out[2] = -dz_dt*w12 + g*sin(beta) - w18*w19;",
        "out[2] = -dz_dt*w12 + g*cos(beta) - w18*w19;",
        (f"{SNOW}::test_frictionless_incline_decouples",)),
    Mutation(
        "S4", "real snow: the friction power's sign, in the generated C (the books no "
        "longer balance)",
        "generated/forward.c",
        "out[4] = -w19*(dz_dt*w18 + w13*w6);",
        "out[4] = w19*(dz_dt*w18 + w13*w6);",
        (f"{SNOW}::test_energy_books_balance_with_every_term",)),
    Mutation(
        "S5", "the direct optimiser's inner model on snow: friction pushes the rider up the "
        "wall (the mu cos(theta) term of B in the emitted arc_length_snow_coefficients)",
        "generated/arclength.c",
        "out[1] = -g*w4*w6*(mu_f*cos(theta) + sin(theta))*cos(beta);",
        "out[1] = -g*w4*w6*(-mu_f*cos(theta) + sin(theta))*cos(beta);",
        (f"{DIRECT_SNOW}::test_inner_model_on_a_circle_is_the_closed_form",
         f"{DIRECT_SNOW}::test_sensitivities_on_snow_match_central_differences")),
    Mutation(
        "S6", "the direct optimiser's inner model on snow loses the drag on the ramp (the "
        "c |P_sigma| D^2 term of A in the emitted arc_length_snow_coefficients)",
        "generated/arclength.c",
        "+ w4*w5)/w0;",
        ")/w0;",
        (f"{DIRECT_SNOW}::test_inner_model_on_a_circle_is_the_closed_form",)),
    Mutation(
        "S7", "the direct optimiser's air height on snow without the drag of the flight "
        "(c w/g_c for ln(1 + c w/g_c) in the apex, in the emitted arc_length_snow_state)",
        "generated/arclength.c",
        "*log1p(w13*w9)/c_drag",
        "*w13*w9/c_drag",
        (f"{DIRECT_SNOW}::test_inner_model_on_a_circle_is_the_closed_form",
         f"{DIRECT_SNOW}::test_the_objective_on_snow_is_the_air_height_of_the_flight_with_drag")),
    Mutation(
        "Q1", "rides by quadrature: dt/dsigma = 1/sqrt(w), the CoM's tangential speed taken "
        "for the feet's sigma' = sqrt(w)/(1 - h kappa), in the generated C",
        "generated/arclength.c",
        "out[1] = (1.0/sqrt(w9));",
        "out[1] = (1.0/sqrt(w));",
        (f"{QUADRATURE}::test_random_rides_agree_with_the_converged_time_domain_ride",)),
    Mutation(
        "Q2", "rides by quadrature: the friction work per sigma without 1 - h kappa (the "
        "work on the feet, not on the CoM), in the generated C",
        "generated/arclength.c",
        "out[3] = -mu_f*w13*w3;",
        "out[3] = -mu_f*w13;",
        (f"{QUADRATURE}::test_random_rides_agree_with_the_converged_time_domain_ride",)),
    Mutation(
        "Q3", "rides by quadrature: the energy change at a junction left out of the pumping "
        "work (the driver keeps w but not hp_ride_junction's work)",
        "halfpipe_cli/native/csrc/ride_quadrature.c",
        "        s.work = y_plus[3];\n",
        "",
        (f"{QUADRATURE}::test_random_rides_agree_with_the_converged_time_domain_ride",)),
    Mutation(
        "R1", "a carved run: the speed along the pipe z'' = sigma'' tan(alpha) for the line's "
        "sigma'' cot(alpha), in the generated C (hp_forward_carve)",
        "generated/forward.c",
        "out[2] = cos_alpha*w28/sin_alpha;",
        "out[2] = sin_alpha*w28/cos_alpha;",
        (f"{RUN}::test_carve_turns_speed_along_the_pipe_into_height",
         f"{RUN}::test_carve_energy_books_close_on_real_snow")),
    Mutation(
        "R2", "a run's landing books (v.N)^2, not half of it, as the energy the snow's impulse "
        "takes, in the generated C (hp_landing)",
        "generated/forward.c",
        "out[2] = -1.0/2.0*(w2*w2);",
        "out[2] = -(w2*w2);",
        (f"{RUN}::test_a_landing_stops_the_velocity_across_the_wall_and_books_it",
         f"{RUN}::test_energy_books_close_at_every_exit_with_snow_and_pumping")),
    Mutation(
        "F1a", "the drag-free flight's apex v_y^2/g_c, not v_y^2/(2 g_c), in the generated C "
        "(every air height of a ride that leaves the ramp)",
        "generated/flight.c",
        "out[0] = com_y - lip_height + (1.0/2.0)*(w0*w0)*w1;",
        "out[0] = com_y - lip_height + (w0*w0)*w1;",
        (CLOSED_FORMS, "tests/cli/test_air_height_cli.py")),
    Mutation(
        "F1b", "the drag-free flight's air time v_y/g_c, not 2 v_y/g_c, in the generated C",
        "generated/flight.c",
        "out[1] = 2*w0*w1;",
        "out[1] = w0*w1;",
        (CLOSED_FORMS,)),
    Mutation(
        "F2", "the drawn drag-free flight falls with g_c, not g_c/2, in t^2, in the generated C",
        "generated/flight.c",
        "out[1] = -1.0/2.0*(t*t)*w0 + t*vy + y0;",
        "out[1] = -(t*t)*w0 + t*vy + y0;",
        (CLOSED_FORMS,)),
    Mutation(
        "E1", "the energy book's start kinetic energy v0^2/g, not v0^2/(2g), in the "
        "generated C (optimise's air_height_from_energy)",
        "generated/flight.c",
        "out[0] = com_y_start - (exit_vx*exit_vx)*w2 - lip_height + (v0*v0)*w2 + w1;",
        "out[0] = com_y_start - (exit_vx*exit_vx)*w2 - lip_height + (v0*v0)*w0 + w1;",
        (ENERGY_BOOK, "tests/design/test_optimise.py::test_the_gain_is_the_extra_pumping_work")),
    Mutation(
        "E2", "the bound on the pumping work without g (the load limit in g taken for m/s^2)",
        "generated/flight.c",
        "out[2] = g*h_rise*max_load;",
        "out[2] = h_rise*max_load;",
        (ENERGY_BOOK, "tests/design/test_optimise.py::test_the_gain_is_the_extra_pumping_work")),
    Mutation(
        "K1", "the work of a kink's impulse without its 1/2 (sigma'^2 (h_s+^2 - h_s-^2)), in "
        "the generated C (the pumping-kink warning's energy)",
        "generated/forward.c",
        "out[1] = (1.0/2.0)*(ds_dt*ds_dt)*w0*(h_s_after + h_s_before);",
        "out[1] = (ds_dt*ds_dt)*w0*(h_s_after + h_s_before);",
        (f"{CLOSED_FORMS}::test_a_kink_s_impulse_is_the_jump_of_the_com_velocity",
         f"{FORWARD}::test_a_kink_of_h_is_ridden_with_its_impulse_and_energy_stated")),
    Mutation(
        "B1", "the baseline circle's CoM speed loses g(R - h)(1 - cos theta), not twice it, "
        "in the generated C (the Euler-Lagrange route's default end time and first guess)",
        "generated/variational.c",
        "const double w7 = fmax(0, (v0*v0) - 2*w6*(w2 - 1));",
        "const double w7 = fmax(0, (v0*v0) - w6*(w2 - 1));",
        (f"{VARIATIONAL}::test_the_baseline_circle_is_the_pendulum_s_energy_book",
         f"{VARIATIONAL}::test_baseline_time_agrees_with_the_equation_of_motion")),
    Mutation(
        "B2", "the least speed that reaches the baseline's lip sqrt(g (R - h)), not "
        "sqrt(2 g (R - h)), in the generated C",
        "generated/variational.c",
        "out[10] = sqrt(2)*sqrt(-w6);",
        "out[10] = sqrt(-w6);",
        (f"{VARIATIONAL}::test_the_baseline_circle_is_the_pendulum_s_energy_book",)),
    Mutation(
        "V1", "the feet acceleration of a reduced state without its v' T term (only v^2 kappa "
        "N), in the generated C (the Euler-Lagrange route's jets x = (alpha, alpha', "
        "alpha''))",
        "generated/variational.c",
        "    out[2] = dv_dt*w0 - w1*w2;\n    out[3] = dv_dt*w1 + w0*w2;",
        "    out[2] = -w1*w2;\n    out[3] = w0*w2;",
        (f"{VARIATIONAL}::"
         "test_the_feet_jet_has_the_reduced_state_s_speed_heading_curvature_and_rate",)),
    Mutation(
        "D1", "the energy drift relative to v0^2/2 only, without the start's speed along the "
        "pipe, in the generated C",
        "generated/flight.c",
        "const double w1 = (1.0/2.0)*(axial_speed_start*axial_speed_start) + (1.0/2.0)*(v0*v0);",
        "const double w1 = (1.0/2.0)*(v0*v0);",
        (f"{CLOSED_FORMS}::test_the_energy_drift_is_the_book_over_the_start_s_kinetic_energy",)),
    Mutation(
        "D3", "the energy book in J that the energy warnings state as the drift times "
        "v0^2/2, without the start's speed along the pipe, in the generated C",
        "generated/flight.c",
        "    out[2] = w0;\n}",
        "    out[2] = w0*(1.0/2.0)*(v0*v0)/w1;\n}",
        (f"{CLOSED_FORMS}::"
         "test_the_energy_warning_states_the_book_with_the_speed_along_the_pipe",)),
    Mutation(
        "D2", "the inclined potential with +z sin(beta) (uphill), in the generated C (the work "
        "of gravity in the work budget)",
        "generated/forward.c",
        "out[0] = g*(com_y*cos(beta) - z*sin(beta));",
        "out[0] = g*(com_y*cos(beta) + z*sin(beta));",
        (f"{CLOSED_FORMS}::test_gravity_s_work_is_minus_the_change_of_the_inclined_potential",
         f"{SNOW}::test_energy_books_balance_with_every_term")),
)


# --- the temporary copy ---------------------------------------------------------------


def tracked_files(root: Path) -> list[str]:
    """Files git knows about plus untracked ones that are not ignored (that exist)."""
    listing = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=root, check=True, capture_output=True).stdout.decode()
    return sorted({name for name in listing.split("\0") if name and (root / name).is_file()})


def copy_tree(root: Path, target: Path) -> None:
    for name in tracked_files(root):
        destination = target / name
        destination.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / name, destination)


def seed_cache(target: Path) -> None:
    """Copy the configured native cache (its built modules) so that unmutated sources
    need no build; mutated ones get new keys and are built here only."""
    configured = os.environ.get("HALFPIPE_CACHE_DIR") or str(
        Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "halfpipe")
    source = Path(configured)
    target.mkdir(parents=True)
    if source.is_dir():
        shutil.copytree(source, target, dirs_exist_ok=True, ignore=shutil.ignore_patterns(
            "*.lock", ".build-*", ".trash-*", ".probe-*"))


# --- running --------------------------------------------------------------------------


def check_patterns(root: Path, mutations: tuple[Mutation, ...]) -> list[str]:
    """The mutations whose old text is not in their file exactly once, with why."""
    problems = []
    for mutation in mutations:
        path = root / mutation.file
        if not path.is_file():
            problems.append(f"{mutation.id}: {mutation.file} does not exist")
            continue
        count = path.read_text().count(mutation.old)
        if count != 1:
            problems.append(f"{mutation.id}: its old text occurs {count} times in "
                            f"{mutation.file} (expected once): {mutation.old!r}")
    return problems


def run_tests(tree: Path, cache: Path, tests: tuple[str, ...]) -> tuple[int, str, float]:
    """pytest on ``tests`` in ``tree``: (exit code, last lines of output, seconds)."""
    env = dict(os.environ, PYTHONPATH=str(tree), HALFPIPE_CACHE_DIR=str(cache),
               PYTHONDONTWRITEBYTECODE="1")
    command = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
               "--no-header", "-o", "addopts=", *tests]
    start = time.monotonic()
    process = subprocess.Popen(command, cwd=tree, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, start_new_session=True)
    try:
        output, _ = process.communicate(timeout=TIMEOUT)
        code = process.returncode
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        output, _ = process.communicate()
        code = -1
    except BaseException:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        raise
    lines = output.decode(errors="replace").strip().splitlines()
    return code, "\n".join(lines[-12:]), time.monotonic() - start


def first_failure(output: str) -> str:
    failed = [line for line in output.splitlines() if line.startswith(("FAILED", "ERROR"))]
    return failed[0] if failed else (output.splitlines() or ["?"])[-1]


def run_mutation(tree: Path, cache: Path, mutation: Mutation) -> tuple[str, str, float]:
    """Apply ``mutation`` in the copy, run its tests, undo it: (verdict, detail, s)."""
    path = tree / mutation.file
    original = path.read_text()
    path.write_text(original.replace(mutation.old, mutation.new, 1))
    try:
        code, output, seconds = run_tests(tree, cache, mutation.tests)
    finally:
        path.write_text(original)
    if code == 0:
        return "SURVIVED", "its tests passed with the bug in place", seconds
    if code == -1:
        return "caught", f"the tests hung (more than {TIMEOUT} s)", seconds
    if code in (1,):
        return "caught", first_failure(output), seconds
    return "ERROR", f"pytest exited {code}: {first_failure(output)}", seconds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", help="comma-separated mutation ids")
    parser.add_argument("--list", action="store_true", help="print the mutations and stop")
    parser.add_argument("--keep", action="store_true", help="keep the temporary copy")
    parser.add_argument("--skip-baseline", action="store_true",
                        help="do not run the tests on the unmutated copy first")
    args = parser.parse_args(argv)
    chosen = MUTATIONS
    if args.only:
        wanted = {item.strip() for item in args.only.split(",")}
        unknown = wanted - {m.id for m in MUTATIONS}
        if unknown:
            parser.error(f"unknown mutation ids: {', '.join(sorted(unknown))}")
        chosen = tuple(m for m in MUTATIONS if m.id in wanted)
    if args.list:
        for m in chosen:
            print(f"{m.id:5} {m.file}: {m.description}\n      tests: {' '.join(m.tests)}")
        return 0
    problems = check_patterns(ROOT, chosen)
    for problem in problems:
        print(f"!!! MUTATION OUT OF DATE -- {problem}\n!!! the code moved: update this "
              f"mutation in tools/mutants.py", file=sys.stderr)
    runnable = tuple(m for m in chosen if not any(p.startswith(f"{m.id}:") for p in problems))
    work = Path(tempfile.mkdtemp(prefix="halfpipe-mutants-"))
    try:
        return _run_all(work, runnable, problems, args.skip_baseline)
    except KeyboardInterrupt:
        print("\ninterrupted: the real tree was not touched", file=sys.stderr)
        return 130
    finally:
        if args.keep:
            print(f"kept {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)


def _run_all(work: Path, mutations: tuple[Mutation, ...], problems: list[str],
             skip_baseline: bool) -> int:
    tree, cache = work / "tree", work / "cache"
    copy_tree(ROOT, tree)
    seed_cache(cache)
    print(f"copy of {ROOT} in {tree}; native cache {cache}", flush=True)
    if not skip_baseline and mutations:
        union = tuple(dict.fromkeys(t for m in mutations for t in m.tests))
        code, output, seconds = run_tests(tree, cache, union)
        print(f"baseline (no mutation): exit {code} in {seconds:.0f} s", flush=True)
        if code != 0:
            print(f"the selected tests fail without any mutation:\n{output}", file=sys.stderr)
            return 2
    results = []
    for mutation in mutations:
        verdict, detail, seconds = run_mutation(tree, cache, mutation)
        results.append((mutation, verdict))
        print(f"{mutation.id:5} {verdict:8} {seconds:5.0f} s  {mutation.description}\n"
              f"      {detail}", flush=True)
    survivors = [m for m, verdict in results if verdict != "caught"]
    print(f"\n{len(results)} mutations run: {len(results) - len(survivors)} caught, "
          f"{len(survivors)} survived or errored"
          + (f", {len(problems)} out of date" if problems else ""))
    for mutation in survivors:
        print(f"  survivor: {mutation.id} ({mutation.file}): {mutation.description}")
    return 1 if survivors or problems else 0


if __name__ == "__main__":
    sys.exit(main())

"""Property-based tests of the command line (issue 9, section 6): configurations generated from
the pydantic schemas, starting from the shipped examples (tests/fuzz_support.py says how), run
through every command, and held to the project standard:

    exit 0 with finite outputs, or exit 2 with exactly one line "flexmotion: error: <key>: ...",
    or, for a solver, exit 1 ("flexmotion: solver failed: ...") or, for arm solve, exit 3
    ("flexmotion: not converged: ..."); never a traceback, never a half-written --out.

This is the bounded run of ``make test`` (about a minute on the 2-core machine): most examples
exercise validation and the cheap commands, a few run the full computations. Every test is
derandomised with no example database, so its verdict is the same on every machine and run.
The long, randomised run with counts by outcome is benchmarks/fuzz.py.
"""

from __future__ import annotations

import tomllib
from typing import Annotated

import fuzz_support as fs
import pytest
from hypothesis import HealthCheck, Phase, example, given, settings
from pydantic import PydanticUserError, TypeAdapter, ValidationError

# deterministic; no shrinking (each run is seconds, and the mutations are already small:
# Hypothesis reports the case as generated); no health check that depends on the clock
BOUNDED = settings(derandomize=True, database=None, deadline=None, phases=(Phase.explicit, Phase.generate),
                   suppress_health_check=list(HealthCheck), print_blob=False)


def bounded(max_examples: int):
    return settings(BOUNDED, max_examples=max_examples)


def check(command: str, case: fs.Case, options=None) -> fs.Outcome:
    outcome, argv, _ = fs.run_case(command, case, options)
    assert not outcome.failed, (f"{case!r}\n$ flexmotion {' '.join(argv[:2])} CONFIG {' '.join(argv[3:])}\n"
                                f"{outcome.describe()}")
    return outcome


# --- the machinery itself ----------------------------------------------------------------

def test_every_schema_field_is_a_fuzz_target():
    """The walk derived from model_fields reaches every field of every model under both
    schemas, from the shipped examples, and can generate values for every one of them."""
    shipped = {p.stem for p in fs.EXAMPLES_DIR.glob("*.toml")}
    assert shipped and shipped == set(fs.EXAMPLES), f"examples no schema accepts: {sorted(shipped - set(fs.EXAMPLES))}"
    for kind, root in fs.SCHEMAS.items():
        names = fs.example_names(kind)
        assert names, f"no shipped example validates against the {kind} schema"
        declared = {(m, f) for m in fs.reachable_models(root) for f in m.model_fields}
        reached = set()
        for name in names:
            for s in fs.slots(root, fs.example_data(name)):
                if s.model is not None:
                    reached.add((s.model, s.path[-1]))
                for category in ("valid", "boundary", "extreme"):   # a strategy exists for it
                    fs.valid_value(s.spec, s.value, category).validate()
                fs.invalid_value(s.spec, s.value).validate()
        missing = sorted(f"{m.__name__}.{f}" for m, f in declared - reached)
        assert not missing, f"fields the fuzzer does not reach: {missing}"


@bounded(150)
@given(fs.toml_documents)
def test_the_toml_writer_round_trips(doc):
    assert fs.same_document(tomllib.loads(fs.toml_dumps(doc)), doc)


def test_the_shipped_examples_round_trip_through_the_writer():
    for name in fs.EXAMPLES:
        data = fs.example_data(name)
        assert tomllib.loads(fs.toml_dumps(data)) == data


@bounded(80)
@given(fs.cases("gantry"), fs.cases("arm"))
def test_field_specs_agree_with_pydantic(gantry_case, arm_case):
    """Where the specs read from the models say a value is certainly refused by a field's own
    constraints, pydantic refuses it, and where they say accepted, pydantic accepts it (the
    models' cross-field rules aside): the constraints were read correctly."""
    for case in (gantry_case, arm_case):
        for m in case.mutations:
            if m.op != "set" or isinstance(m.path[-1], int):
                continue
            base = fs.apply(fs.example_data(case.example), case.mutations[:case.mutations.index(m)])
            slot = next(s for s in fs.slots(fs.SCHEMAS[case.kind], base) if s.path == m.path)
            verdict = fs.refuses(slot.spec, m.value)
            if verdict is None:
                continue
            errors = _field_errors(slot.model, m.path[-1], m.value)
            if verdict:
                assert errors, f"{fs.dotted(m.path)} = {m.value!r}: the spec refuses it, pydantic takes it"
            else:
                assert not errors, f"{fs.dotted(m.path)} = {m.value!r}: the spec accepts it, pydantic says {errors}"


def _field_errors(model, field: str, value) -> list:
    """pydantic's errors when ``value`` is validated as ``model``'s ``field`` alone."""
    info = model.model_fields[field]
    tp = Annotated[(info.annotation, *info.metadata)] if info.metadata else info.annotation
    try:
        adapter = TypeAdapter(tp, config={"strict": True})     # as the models' own config
    except PydanticUserError:                                   # a model: it has that config
        adapter = TypeAdapter(tp)
    try:
        adapter.validate_python(value)
        return []
    except ValidationError as exc:
        return exc.errors()


# --- cheap commands: mostly validation -------------------------------------------------------

def issue_case(example: str, *settings_: tuple) -> fs.Case:
    """A case from the table of issue 9, section 2: values that validation accepted and that
    then crashed (they must now compute or be refused)."""
    return fs.Case(example, tuple(fs.setting(example, path, value, "issue-9") for path, value in settings_))


@pytest.mark.slow
@bounded(100)
@pytest.mark.slow
@given(fs.cases("gantry", max_mutations=2, mix=fs.MIX_BROAD, cheap=True))
@example(issue_case("gantry_chip_mounter", (("beam", "length"), 1e300)))
@example(issue_case("gantry_chip_mounter", (("requirements", "sync_error_normal"), 1e300)))
@example(issue_case("gantry_chip_mounter", (("move", "max_velocity"), 1e-300)))
@example(issue_case("gantry_chip_mounter", (("move", "distance"), 1e300)))
def test_gantry_modes_and_error(case):
    check("gantry modes", case)
    check("gantry error", case)


@pytest.mark.slow
@bounded(40)
@pytest.mark.slow
@given(fs.cases("arm", max_mutations=2, mix=fs.MIX_BROAD, cheap=True))
@example(issue_case("arm_paper", (("links", 0, "hub_mass"), 1e300)))
@example(issue_case("arm_paper", (("links", 1, "tip_mass"), 1e300)))
@example(issue_case("arm_paper", (("links", 0, "area"), 1e300)))
@example(issue_case("arm_paper", (("model", "gravity"), [1e300, 0.0])))
@example(issue_case("arm_paper", (("move", "dt"), 1e-300)))
@example(issue_case("arm_paper", (("move", "duration"), 1e300)))
def test_arm_rigid_torques_and_simulate(case):
    check("arm rigid-torques", case)
    check("arm simulate", case, ("--t-end", "0.05"))


# --- full computations: a few, with values validation accepts ---------------------------------

@pytest.mark.slow
@bounded(6)
@pytest.mark.slow
@given(fs.cases("gantry", max_mutations=1, mix=fs.MIX_VALID, cheap=True))
@example(issue_case("gantry_chip_mounter", (("move", "max_velocity"), 1e-300)))
@example(issue_case("gantry_chip_mounter", (("move", "distance"), 1e300)))
def test_gantry_simulate(case):
    check("gantry simulate", case)


@bounded(4)
@given(fs.cases("gantry", max_mutations=1, mix=fs.MIX_VALID, cheap=True))
def test_gantry_sweep(case):
    check("gantry sweep", case)


@pytest.mark.slow
@bounded(2)
@pytest.mark.slow
@given(fs.cases("gantry", max_mutations=1, mix=fs.MIX_VALID, cheap=True))
@example(issue_case("gantry_chip_mounter", (("beam", "length"), 1e300)))
@example(issue_case("gantry_chip_mounter", (("requirements", "sync_error_normal"), 1e300)))
def test_gantry_design(case):
    check("gantry design", case)


@bounded(4)
@given(fs.cases("arm", max_mutations=1, mix=fs.MIX_VALID, cheap=True))
@example(issue_case("arm_paper", (("links", 0, "area"), 1e300)))
def test_arm_solve(case):
    check("arm solve", case, ("--no-figures", "--no-verify"))

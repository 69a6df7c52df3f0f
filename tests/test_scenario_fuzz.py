"""Property: whatever a hand edit does to a shipped scenario, the loader either accepts it or
raises its own one-line ScenarioError, never anything else (issue 6)."""
import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from subopt.errors import ScenarioError
from subopt.scenario import load_scenario

from .conftest import SCENARIOS

FILES = ["blow_test.yaml", "emergency_rise.yaml", "roll_instability.yaml"]
VESSEL = SCENARIOS / "vessels" / "generic_70m.yaml"

values = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.lists(st.floats(allow_nan=False, allow_infinity=False, width=32), max_size=4),
    st.dictionaries(st.text(max_size=6), st.integers(-5, 5), max_size=2),
    st.just(str(VESSEL)), st.just("fixed"), st.just([0, 1]),
)


def paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from paths(v, prefix + (i,))


def mutate(data, path, action, value):
    if not path:
        return value if action == "replace" else data
    parent = data
    for p in path[:-1]:
        parent = parent[p]
    key = path[-1]
    if action == "replace":
        parent[key] = value
    elif action == "delete":
        del parent[key]
    elif action == "add" and isinstance(parent, dict):
        parent[f"extra_{abs(hash(str(value))) % 97}"] = value
    elif action == "add" and isinstance(parent, list):
        parent.append(value)
    return data


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(FILES + ["vessel"]), st.integers(0, 10**6),
       st.sampled_from(["replace", "delete", "add"]), values)
def test_the_loader_only_raises_its_own_error(which, pick, action, value):
    if which == "vessel":
        data = yaml.safe_load(VESSEL.read_text())
    else:
        data = yaml.safe_load((SCENARIOS / which).read_text())
        if "vessel" in data:
            v = data["vessel"]
            if isinstance(v, dict):
                v["file"] = str(VESSEL)
            else:
                data["vessel"] = str(VESSEL)
    candidates = list(paths(data))
    data = mutate(data, candidates[pick % len(candidates)], action, value)
    with tempfile.TemporaryDirectory() as d:
        if which == "vessel":
            vpath = Path(d) / "vessel.yaml"
            vpath.write_text(yaml.safe_dump(data, allow_unicode=True))
            text = (SCENARIOS / "emergency_rise.yaml").read_text().replace(
                "vessel: generic_70m", f"vessel: {vpath}")
        else:
            try:
                text = yaml.safe_dump(data, allow_unicode=True)
            except (ValueError, yaml.YAMLError):
                return
        p = Path(d) / "s.yaml"
        p.write_text(text)
        try:
            load_scenario(p)
        except ScenarioError as exc:
            assert "\n" not in str(exc)

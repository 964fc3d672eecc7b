"""Property-based tests of parameter validation, over every node's table of every experiment.

What must hold for any proposed change: a valid value is accepted (normalised to the declared
type); a wrong type, NaN/inf, a value out of range, a wrong array length, an unknown name or a
read-only change after start-up is refused with a reason naming the parameter; and a batch with
one bad change applies nothing.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rig_common.core.experiments import experiments
from rig_common.core.parameters import Param, ParameterError, ParamTable


def _tables() -> dict[str, ParamTable]:
    out = {}
    for exp in experiments().values():
        for node in exp.nodes:
            out.setdefault(node.name, node.param_table())
    return out


TABLES = _tables()
PARAMS = [(node, p) for node, table in TABLES.items() for p in table]
SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def ids(item) -> str:
    return f"{item[0]}:{item[1].name}"


def scalar_strategy(p: Param) -> st.SearchStrategy:
    t = p.element_type
    if t is bool:
        return st.booleans()
    if t is str:
        return st.sampled_from(p.choices) if p.choices else st.text(max_size=20)
    lo, hi = p.range if p.range else (-1e6, 1e6)
    if t is int:
        return st.integers(int(math.ceil(max(lo, -1e9))), int(math.floor(min(hi, 1e9))))
    return st.floats(max(lo, -1e12), min(hi, 1e12), allow_nan=False)


def valid_strategy(p: Param) -> st.SearchStrategy:
    if not p.is_array:
        return scalar_strategy(p)
    n = p.length
    return st.lists(scalar_strategy(p), min_size=n or 0, max_size=n or 5)


def wrong_type_strategy(p: Param) -> st.SearchStrategy:
    t = p.element_type
    others = {
        bool: st.one_of(st.integers(), st.floats(), st.text(max_size=5)),
        int: st.one_of(st.booleans(), st.floats(allow_nan=False), st.text(max_size=5)),
        float: st.one_of(st.booleans(), st.text(max_size=5), st.none()),
        str: st.one_of(st.integers(), st.floats(), st.booleans(), st.none()),
    }[t]
    if p.is_array:
        n = p.length or 1
        return st.one_of(others, st.lists(others, min_size=n, max_size=n))
    return st.one_of(others, st.lists(scalar_strategy(p), min_size=1, max_size=3))


def _accepts(table: ParamTable, name: str, value) -> bool:
    try:
        table.apply(table.defaults(), {name: value}, startup=True)
    except ParameterError:
        return False
    return True


@pytest.mark.parametrize("item", PARAMS, ids=ids)
@SETTINGS
@given(data=st.data())
def test_valid_values_are_accepted_unless_a_rule_says_why(item, data):
    node, p = item
    table = TABLES[node]
    value = data.draw(valid_strategy(p))
    try:
        snap = table.apply(table.defaults(), {p.name: value}, startup=True)
    except ParameterError as exc:
        # Only a cross-parameter rule may refuse a value that passes the declaration's checks.
        assert p.check(value) is not None
        assert str(exc)
        return
    got = snap[p.name]
    assert got == (tuple(value) if p.is_array else value)
    assert type(got[0] if p.is_array and got else got) in (p.element_type, tuple)


@pytest.mark.parametrize("item", PARAMS, ids=ids)
@SETTINGS
@given(data=st.data())
def test_wrong_types_are_refused_with_the_name(item, data):
    node, p = item
    value = data.draw(wrong_type_strategy(p))
    with pytest.raises(ParameterError, match=p.name.replace(".", r"\.")):
        TABLES[node].apply(TABLES[node].defaults(), {p.name: value}, startup=True)


FLOATS = [i for i in PARAMS if i[1].element_type is float]
RANGED = [i for i in PARAMS if i[1].range is not None and i[1].element_type in (int, float)]
FIXED = [i for i in PARAMS if i[1].is_array and i[1].length]


@pytest.mark.parametrize("item", FLOATS, ids=ids)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_floats_are_refused(item, bad):
    node, p = item
    value = [bad] * (p.length or 1) if p.is_array else bad
    assert not _accepts(TABLES[node], p.name, value)


@pytest.mark.parametrize("item", RANGED, ids=ids)
@SETTINGS
@given(data=st.data())
def test_out_of_range_is_refused(item, data):
    node, p = item
    lo, hi = p.range
    outside = []
    if math.isfinite(hi) and hi < 1e300:
        eps = max(1e-6, abs(hi) * 1e-9)
        outside.append(st.floats(hi + eps, hi + 10 * (abs(hi) + 1), allow_nan=False))
    if math.isfinite(lo) and lo > -1e300:
        eps = max(1e-6, abs(lo) * 1e-9)
        outside.append(st.floats(lo - 10 * (abs(lo) + 1), lo - eps, allow_nan=False))
    if not outside:
        return
    x = data.draw(st.one_of(outside))
    x = int(math.floor(x)) if x < lo else int(math.ceil(x)) if p.element_type is int else x
    if p.element_type is float:
        x = float(x)
    if lo <= x <= hi:
        return
    value = [x] * (p.length or 1) if p.is_array else x
    with pytest.raises(ParameterError, match="outside"):
        TABLES[node].apply(TABLES[node].defaults(), {p.name: value}, startup=True)


@pytest.mark.parametrize("item", FIXED, ids=ids)
@pytest.mark.parametrize("delta", [-1, 1])
def test_wrong_array_length_is_refused(item, delta):
    node, p = item
    default = list(p.check(p.default))
    value = [*default, default[0]] if delta > 0 else default[:-1]
    with pytest.raises(ParameterError, match="elements"):
        TABLES[node].apply(TABLES[node].defaults(), {p.name: value}, startup=True)


@pytest.mark.parametrize("node", sorted(TABLES))
def test_read_only_and_unknown_names_are_refused_after_start(node):
    table = TABLES[node]
    current = table.defaults()
    for p in table:
        if p.read_only:
            with pytest.raises(ParameterError, match="read-only"):
                table.apply(current, {p.name: p.default})
    with pytest.raises(ParameterError, match="no such parameter"):
        table.apply(current, {"no_such_parameter": 1.0})


@pytest.mark.parametrize("node", sorted(TABLES))
@SETTINGS
@given(data=st.data())
def test_a_batch_with_one_bad_change_applies_nothing(node, data):
    table = TABLES[node]
    writable = [p for p in table if not p.read_only]
    if len(writable) < 2:
        return
    good_p, bad_p = data.draw(st.permutations(writable))[:2]
    good = data.draw(valid_strategy(good_p))
    bad = data.draw(wrong_type_strategy(bad_p))
    current = table.defaults()
    before = dict(current)
    with pytest.raises(ParameterError):
        table.apply(current, {good_p.name: good, bad_p.name: bad})
    assert dict(current) == before


def test_merged_table_keeps_one_declaration_of_shared_names_and_refuses_a_conflict():
    from rig_common.core.parameters import merged_table

    shared = Param("rate", float, 10.0, "loop rate", (1.0, 100.0), unit="Hz")
    a = ParamTable([shared, Param("k_a", float, 1.0, "gain a", (0.0, 5.0))])
    b = ParamTable(
        [
            Param("rate", float, 10.0, "the other text", (1.0, 100.0), unit="Hz"),
            Param("k_b", int, 2, "gain b", (0, 9)),
        ],
        rules=[lambda v: "k_b above rate" if v["k_b"] > v["rate"] else None],
    )
    merged = merged_table(a, b, descriptions={"rate": "one rate for both"})
    assert [p.name for p in merged] == ["rate", "k_a", "k_b"]
    assert merged.params["rate"].description == "one rate for both"
    with pytest.raises(ParameterError, match="k_b above rate"):  # b's rule holds in the merge
        merged.apply(merged.defaults(), {"rate": 1.0})
    other_range = ParamTable([Param("rate", float, 10.0, "loop rate", (1.0, 50.0), unit="Hz")])
    with pytest.raises(ValueError, match="'rate' is declared differently"):
        merged_table(a, other_range)

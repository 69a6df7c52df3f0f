"""The robust-fill probe measures what docs/performance.md says: a second case more than
doubles the KKT factor (the shared controls widen the fronts), under AMD and in MUMPS."""
from studies.robust_fill import fill


def test_a_second_case_more_than_doubles_the_factor():
    one, two = fill(1), fill(2)
    assert two["kkt_size"] < 2 * one["kkt_size"]           # the controls are shared ...
    assert two["amd_factor_nonzeros"] > 2 * one["amd_factor_nonzeros"]   # ... the fill is not
    assert two["mumps_factor_numbers"] > 2 * one["mumps_factor_numbers"]

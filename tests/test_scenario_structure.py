"""Scenario files: ``[design.lmi] structure`` (the network LMI's LK-matrix structure).

The file's value goes through the rules of ``design(lmi_options={"structure": ...})``; an
invalid value, or the key on a problem of the paper's class, is a ScenarioError naming
``design.lmi.structure``.
"""

import re

import pytest

from tvof_control.errors import ScenarioError
from tvof_control.io.scenario import data_path, dump_scenario, load_scenario


def _directed_file(tmp_path, structure: str) -> str:
    txt = data_path("directed_example").read_text()
    txt, n = re.subn(r"(?m)^K1 = \[\[0\.7624.*$", 'K1 = "lmi"', txt)
    assert n == 1
    path = tmp_path / "directed_lmi.toml"
    path.write_text(txt + f"\n[design.lmi]\nstructure = {structure}\n")
    return str(path)


def test_a_structure_list_reaches_the_network_synthesis(tmp_path):
    sc = load_scenario(_directed_file(tmp_path, '["agent", "kron"]'))
    assert sc.design_options["K1"] == "lmi"
    assert sc.design_options["lmi_options"] == {"structure": ("agent", "kron")}
    d = sc.design()
    # "auto" would start with "kron": the file's order was used
    assert d.certificate.details["synthesis_structure"] == "agent"
    assert d.certified is True and d.certificate.feasible
    # the synthesized K1 is exactly stable at the delay bounds in every topology
    theta, _ = d.network_margin
    assert theta > 1.0
    assert max(d.network.abscissa.values()) < 0


def test_a_single_structure_string_is_kept_and_written_back(tmp_path):
    sc = load_scenario(_directed_file(tmp_path, '"kron"'))
    assert sc.design_options["lmi_options"]["structure"] == "kron"
    again = tmp_path / "again.toml"
    again.write_text(dump_scenario(sc))
    assert load_scenario(str(again)).design_options["lmi_options"] == {"structure": "kron"}


@pytest.mark.parametrize("value, message", [
    ('"bogus"', "design.lmi.structure = 'bogus' is not a structure of the network LMI's "
                "Lyapunov-Krasovskii matrices: use 'auto', one of 'full', 'agent', 'kron' or a "
                "non-empty list of them (tried in order)"),
    ("[]", "design.lmi.structure = []: use 'auto', one of"),
    ('["kron", "diag"]', "design.lmi.structure = ['kron', 'diag']: use 'auto'"),
    ("3", "design.lmi.structure = 3: use 'auto'"),
])
def test_an_invalid_structure_names_the_file_key(tmp_path, value, message):
    with pytest.raises(ScenarioError) as info:
        load_scenario(_directed_file(tmp_path, value))
    assert message in str(info.value)


def test_structure_on_a_paper_class_file_is_refused(tmp_path):
    txt = data_path("example1").read_text()
    txt, n = re.subn(r"(?m)^K1 = .*$", 'K1 = "lmi"', txt)
    assert n == 1
    path = tmp_path / "ex1.toml"
    path.write_text(txt + '\n[design.lmi]\nstructure = "kron"\n')
    with pytest.raises(ScenarioError, match=r"design\.lmi 'structure': an option of the "
                       r"network LMI, for directed or per-link delay problems only; this "
                       r"problem \(undirected topologies, one delay\) uses "
                       r"tvof_control\.lmi\.observer_gain"):
        load_scenario(str(path))


@pytest.mark.parametrize(("extra", "expect"), [
    ('merge_groups = "auto"\nmax_seconds = 120', {"merge_groups": "auto", "max_seconds": 120.0}),
    ("merge_groups = [[0], [1]]", {"merge_groups": [[0], [1]]}),
    ("merge_groups = 2", {"merge_groups": 2}),
])
def test_design_lmi_takes_merge_groups_and_max_seconds(extra, expect):
    text = re.sub(r"^K1 = \[\[.*?\]\]\n", 'K1 = "lmi"\n', data_path("directed_example")
                  .read_text(), flags=re.M | re.S)
    sc = load_scenario(text + "\n[design.lmi]\n" + extra + "\n")
    assert sc.design_options["lmi_options"] == expect


@pytest.mark.parametrize(("extra", "match"), [
    ('merge_groups = "x"', r'design.lmi.merge_groups: expected "auto"'),
    ("merge_groups = 0", "design.lmi.merge_groups"),
    ("merge_groups = [[0], [-1]]", r"design.lmi.merge_groups\[1\]\[0\]"),
    ("max_seconds = -1", "design.lmi.max_seconds: expected a positive number"),
])
def test_design_lmi_refuses_bad_merge_groups_and_max_seconds(extra, match):
    text = re.sub(r"^K1 = \[\[.*?\]\]\n", 'K1 = "lmi"\n', data_path("directed_example")
                  .read_text(), flags=re.M | re.S)
    with pytest.raises(ScenarioError, match=match):
        load_scenario(text + "\n[design.lmi]\n" + extra + "\n")

"""Real networks in scenario files, the CLI, the summaries and the studies (issue 26).

The simulator's own accuracy against the independent piecewise reference
(tests/communication_reference.py) is tested with the simulator; here: that a
``[communication]`` table reaches ``simulate``, is refused when wrong with the field's
name, and that every summary that shows a delay certificate beside a networked simulation
says the certificate assumes continuous links.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import tvof_control as tv
from tvof_control.app.network import certificate_scope, describe_communication
from tvof_control.cli import main
from tvof_control.errors import ScenarioError
from tvof_control.io import data_path, dump_scenario, load_scenario
from tvof_control.studies import StudyError

EX1 = data_path("example1").read_text(encoding="utf-8")


def _with(table: str) -> str:
    return EX1 + "\n[communication]\n" + table + "\n"


# ----------------------------------------------------------------------------- scenario files


def test_communication_table_builds_the_model_and_round_trips():
    sc = load_scenario(_with("period = 0.1\nloss = 0.2\nseed = 3\nquantization = 0.01"))
    assert sc.communication == tv.Communication(period=0.1, loss=0.2, seed=3,
                                                quantization=0.01)
    assert repr(sc).endswith("t_final=50, Communication(period=0.1, loss=0.2, seed=3, "
                             "quantization=0.01)>")
    again = load_scenario(dump_scenario(sc))
    assert again.communication == sc.communication
    trig = load_scenario(_with("check_period = 0.01\n[communication.trigger]\nc0 = 0.5\n"
                               "c1 = 2\nalpha = 0.1"))
    assert trig.communication == tv.Communication(
        check_period=0.01, trigger=tv.EventTrigger(c0=0.5, c1=2.0, alpha=0.1))
    # no table: continuous links, the paper's case, and the repr as before
    plain = load_scenario(EX1)
    assert plain.communication is None and "Communication" not in repr(plain)
    # a loss probability without a seed draws with seed 0 (reproducible)
    assert load_scenario(_with("period = 0.1\nloss = 0.1")).communication.seed == 0


@pytest.mark.parametrize("table, message", [
    ("perod = 0.1", r"communication\.perod: unknown key 'perod' \(did you mean 'period'\?\)"),
    ("period = -1", r"communication\.period: expected a positive number, got -1"),
    ("period = 'fast'", r"communication\.period: expected a number, got a string"),
    ("period = 100", r"communication\.period: 100 s is longer than t_final \(50 s\)"),
    ("loss = 0.2", r"communication: give exactly one sending rule: period = T"),
    ("period = 0.1\ncheck_period = 0.01", r"communication: give exactly one sending rule"),
    ("check_period = 0.01", r"communication\.trigger: missing required table"),
    ("period = 0.1\n[communication.trigger]\nc0 = 1", r"communication\.trigger: a trigger is "
                                                       r"for event-triggered sending"),
    ("check_period = 0.1\n[communication.trigger]\nc0 = -1",
     r"communication\.trigger\.c0: expected a number >= 0, got -1"),
    ("check_period = 0.1\n[communication.trigger]\nc = 1",
     r"communication\.trigger\.c: unknown key 'c' \(did you mean 'c1'\?\)"),
    ("period = 0.1\nloss = 1.0", r"communication\.loss: expected a probability in \[0, 1\)"),
    ("period = 0.1\nloss = -0.1", r"communication\.loss: expected a number >= 0"),
    ("period = 0.1\nseed = 2", r"communication\.seed: a seed is used only with a loss "
                               r"probability"),
    ("period = 0.1\nloss = 0.1\nseed = 1.5", r"communication\.seed: expected an integer"),
    ("period = 0.1\nquantization = 0", r"communication\.quantization: expected a positive"),
])
def test_bad_communication_tables_name_the_field(table, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(_with(table))


def test_bundled_network_example_is_example1_with_sampled_lossy_links():
    sc = load_scenario(data_path("network_example1"))
    ex = load_scenario(data_path("example1"))
    assert sc.communication == tv.Communication(period=0.1, loss=0.2, seed=3,
                                                quantization=0.01)
    assert np.array_equal(sc.problem.S, ex.problem.S) and sc.t_final == ex.t_final
    assert [np.array_equal(a, b) for a, b in zip(sc.K2, ex.K2, strict=True)] == [True] * 4


# ----------------------------------------------------------------------------- summaries


def test_scope_note_says_what_the_certificates_exclude():
    assert certificate_scope(None) is None
    s = certificate_scope(tv.Communication(period=0.1, loss=0.2))
    assert "assume continuous links" in s and "sigma + T = sigma + 0.1 s" in s
    assert "rate 1" in s and "delta < 1 excludes" in s and "lost packet" in s
    assert "quantization" not in s
    tr = certificate_scope(tv.Communication(check_period=0.01, trigger=tv.EventTrigger(c0=1),
                                            quantization=0.5))
    assert "at least h = 0.01 s" in tr and "quantization adds" in tr and "lost" not in tr
    assert describe_communication(tv.Communication(
        check_period=0.01, trigger=tv.EventTrigger(c0=0.5, c1=2.0, alpha=0.1))) == (
        "event-triggered links: every agent checks every h = 0.01 s and sends when its value "
        "moved by >= 0.5 + 2 exp(-0.1 t) since its last send")


def test_reproduce_a_networked_file_simulates_it_and_says_the_certificate_does_not_cover_it():
    r = tv.reproduce("network_example1", t_final=2.0, certify=True, bisection=False,
                     bracket=False)
    sim = r.simulation
    assert sim.communication == tv.Communication(period=0.1, loss=0.2, seed=3,
                                                 quantization=0.01)
    assert sim.sends.tolist() == [20] * 7                       # t = 0, 0.1, ..., 1.9
    text = " ".join(r.text.split())
    assert ("Links: sampled links: every agent sends every T = 0.1 s; packets lost with "
            "probability 0.2 (Bernoulli per receiver, sender and packet, seed 3); sent values "
            "quantized with step 0.01.") in text
    assert "sends: follower1 20, follower2 20" in text and "leader7 20" in text
    pc = sim.packets
    assert (f"packets on {len(pc.links)} links: {int(pc.delivered.sum())} delivered, "
            f"{int(pc.lost.sum())} lost") in text
    assert "result: CERTIFIED" in text
    assert ("note: the delay certificates of this package assume continuous links") in text
    assert text.index("note: the delay certificates") > text.index("K1 certificate")
    net = r.json["communication"]
    assert net["model"] == {"period": 0.1, "loss": 0.2, "seed": 3, "quantization": 0.01}
    assert net["simulation"]["sends"] == [20] * 7
    assert net["simulation"]["sends_per_second"] == pytest.approx(10.0)
    assert net["simulation"]["packets"]["lost_total"] == int(pc.lost.sum())
    assert net["simulation"]["packets"]["loss_fraction"] == pytest.approx(pc.loss_fraction)
    assert "assume continuous links" in net["certificate_scope"]
    # without a certificate shown there is no note to make
    r2 = tv.reproduce("network_example1", t_final=1.0, certify=False, bisection=False)
    assert "Links: sampled links" in r2.text and "note: the delay certificates" not in r2.text
    assert r2.json["communication"]["certificate_scope"] is None
    # continuous links: no Links section at all
    r3 = tv.reproduce("example2", t_final=0.5, certify=False, bisection=False)
    assert "Links:" not in r3.text and "communication" not in r3.json


def test_cli_simulates_a_networked_file_with_the_raster_figure(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["simulate", "network_example1", "--out", str(out), "--t-final", "2",
                 "--certify", "--quiet"])
    assert code == 0, capsys.readouterr().err
    summary = " ".join((out / "summary.txt").read_text().split())
    assert "Links: sampled links" in summary and "assume continuous links" in summary
    data = json.loads((out / "summary.json").read_text())
    assert data["communication"]["simulation"]["sends"] == [20] * 7
    assert (out / "figures" / "send_instants.png").is_file()
    assert "figures/send_instants.png" in data["figures"]["files"]


# ----------------------------------------------------------------------------- studies


def test_network_metrics_and_a_reduced_bundled_study():
    """2 x 2 points of the bundled loss x threshold study (3 s horizon), two loss seeds."""
    from tvof_control.studies import Study
    from tvof_control.studies.files import read_study_file

    f = read_study_file("study_network_example1")
    st = f.study
    assert st.shape == (4, 4, 3) and st.dims == ("communication.loss",
                                                  "communication.trigger.c0", "seed")
    metrics = ["tracking_error_final", "sends_per_second", "loss_fraction"]
    small = Study(st.build, {"communication.loss": [0.0, 0.4],
                             "communication.trigger.c0": [0.0, 1.0]},
                  seeds=[0, 1], metrics=metrics, simulate={"t_final": 3.0})
    ds = small.run()
    assert set(np.ravel(ds.status.values)) == {"ok"}
    # each point against its own simulation, computed here directly
    for loss, c0, seed in ((0.4, 1.0, 1), (0.0, 0.0, 0)):
        sc = st.build({"communication.loss": loss, "communication.trigger.c0": c0}, seed)
        assert sc.communication.seed == seed and sc.communication.trigger.c0 == c0
        sim = tv.simulate(sc.design(), 3.0, sc.x0, sc.z0, sc.zeta0,
                          communication=sc.communication)
        at = {"communication.loss": loss, "communication.trigger.c0": c0, "seed": seed}
        assert float(ds.sends_per_second.sel(at)) == pytest.approx(sim.sends.sum() / (7 * 3.0))
        assert float(ds.loss_fraction.sel(at)) == pytest.approx(sim.packets.loss_fraction)
        assert float(ds.tracking_error_final.sel(at)) == pytest.approx(
            float(np.linalg.norm(sim.tracking_error[-1])))
    lf = ds.loss_fraction
    assert float(lf.sel({"communication.loss": 0.0}).max()) == 0.0
    hi = lf.sel({"communication.loss": 0.4}).values
    assert (hi > 0.2).all() and (hi < 0.6).all()
    # the two seeds draw different losses; a larger threshold sends less
    assert float(lf.sel({"communication.loss": 0.4, "communication.trigger.c0": 1.0,
                         "seed": 0})) != float(lf.sel({"communication.loss": 0.4,
                                                       "communication.trigger.c0": 1.0,
                                                       "seed": 1}))
    sps = ds.sends_per_second.sel({"communication.loss": 0.0, "seed": 0}).values
    assert sps[1] < sps[0]


def test_network_metrics_refuse_continuous_links_and_loss_seed_needs_a_loss():
    from tvof_control.studies import Study
    from tvof_control.studies.files import ScenarioFile

    build = ScenarioFile("example1")
    ds = Study(build, {"t_final": [2.0]}, metrics=["sends_per_second"],
               simulate={"t_final": 1.0}).run()
    assert ds.status.values.ravel().tolist() == ["failed"]
    assert "sends_per_second needs a communication model" in str(ds.error.values.ravel()[0])
    with pytest.raises(StudyError, match="random.loss_seed: the scenario has no loss"):
        ScenarioFile("example1", set={"communication.period": 0.1},
                     random={"loss_seed": True})({}, 0)
    with pytest.raises(StudyError, match="random.loss_seed: expected true or false"):
        ScenarioFile("example1", random={"loss_seed": 1})


def test_cli_study_over_communication_keys(tmp_path):
    """The bundled study's keys from the command line, reduced to 2 x 2 points of 2 s:
    the store, the summary and the charts over dotted communication keys."""
    import pandas as pd

    bundled = data_path("study_network_example1").read_text(encoding="utf-8")
    small = (bundled.replace('"communication.loss" = [0.0, 0.25, 0.5, 0.75]',
                             '"communication.loss" = [0.0, 0.5]')
             .replace('"communication.trigger.c0" = [0.0, 1.0, 2.0, 3.0]',
                      '"communication.trigger.c0" = [0.0, 2.0]')
             .replace("seeds = 3", "seeds = 1").replace("t_final = 30.0", "t_final = 2.0"))
    assert small.count("[0.0, 0.5]") == 1 and "t_final = 2.0" in small
    f = tmp_path / "small.toml"
    f.write_text(small)
    out = tmp_path / "out"
    assert main(["study", str(f), "--out", str(out), "--quiet"]) == 0
    table = pd.read_csv(out / "summary.csv")
    assert len(table) == 4 and set(table.status) == {"ok"}
    assert (table.loc[table["communication.loss"] == 0.0, "loss_fraction"] == 0).all()
    assert (table.loc[table["communication.loss"] == 0.5, "loss_fraction"] > 0.2).all()
    names = {p.name for p in (out / "figures").glob("*.png")}
    assert any(n.startswith("stability_tracking_error_final") for n in names)
    assert any(n.startswith("study_sends_per_second") for n in names)

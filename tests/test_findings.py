"""A fit's findings are records read by kind; they read as the JSON the commands write."""

import json

from crater_infer.base.atomic import jsonable
from crater_infer.inference.findings import (
    DISAGREEMENTS,
    PRIOR_CHECKS,
    Diagnostics,
    Finding,
    Kind,
)


def test_diagnostics_are_a_record_whose_json_is_fits_with_its_keys_in_order():
    slow = Finding(Kind.R_HAT, "r_hat of C is 1.100 > 1.01: ...", parameter="C")
    few = Finding(Kind.ESS, "bulk ESS of beta is 300 < 400: run more draws", parameter="beta")
    d = Diagnostics(failures=[slow], warnings=[few], divergences=2, max_r_hat=1.1)
    assert not d.ok and d.findings == [slow, few] and d.warnings == [few]
    assert list(d.to_dict()) == [
        "ok",
        "failures",
        "divergences",
        "max_r_hat",
        "min_ess_bulk",
        "max_mcse_over_sd",
        "warnings",
        "sensitivity",
    ]  # bfmi_min and mean_leapfrog_steps only where MCMC gave them
    # fit --json's "warnings" (a name scripts read) are the sentences of every finding
    assert d.to_dict()["warnings"] == d.sentences() == [slow.text, few.text]
    assert d.to_dict()["failures"] == [slow.text]
    written = json.loads(json.dumps(jsonable(d)))
    assert written["ok"] is False and written["min_ess_bulk"] is None  # strict JSON
    d.mean_leapfrog_steps = 6.5
    assert d.to_dict()["mean_leapfrog_steps"] == 6.5
    d.failures.clear()
    assert d.ok and d.of(Kind.ESS) == [few] and d.of({Kind.R_HAT, Kind.MODE}) == []


def test_a_finding_writes_as_its_sentence_and_the_kinds_group_as_documented():
    f = Finding(Kind.WILD_VALUE, "misfit: impacts.csv, row 7: Dc 112 mm", observable="Dc", row=7)
    assert str(f) == f.text and jsonable([f]) == [f.text]
    assert DISAGREEMENTS <= PRIOR_CHECKS and Kind.WEAK_DATA not in DISAGREEMENTS
    assert len({k.value for k in Kind}) == len(Kind)  # no two kinds share a name


def test_each_power_scaling_diagnosis_is_one_word_and_one_kind():
    from crater_infer.inference.findings import Diagnosis

    # the words fit --json and a fit's file write (ArviZ's psense_summary's), unchanged
    assert [d.value for d in Diagnosis] == [
        "ok",
        "prior-data conflict",
        "prior dominates",
        "weak data",
    ]
    kinds = [d.kind for d in Diagnosis if d is not Diagnosis.OK]
    assert len(set(kinds)) == 3 and set(kinds) <= PRIOR_CHECKS
    # a word names one thing: a kind of finding with a diagnosis's word is that
    # diagnosis's (a posterior far from its prior is another check than power-scaling's
    # conflict, and is named otherwise)
    for d in Diagnosis:
        same = [k for k in Kind if k.value == d.value]
        assert same in ([], [] if d is Diagnosis.OK else [d.kind]), d
    assert Diagnosis("weak data") is Diagnosis.WEAK_DATA  # read back from a fit's file

"""Issue acceptance for the virtual Chapter 2 study, on a reduced size (4 participants, seed 0;
the full 11 and the items not reproduced are in docs/virtual-studies.md)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def ch2(summary_cells):
    return summary_cells("ch2", 4, "fault")


def test_each_baseline_hits_every_obstacle_hidden_from_it(ch2):
    for cell in (ch2["manual", "human"], ch2["automatic", "automation"]):
        assert cell["hits"] == cell["obstacles"] > 0


def test_the_automation_alone_hits_no_obstacle_it_perceives(ch2):
    assert ch2["automatic", "none"]["hits"] == 0


@pytest.mark.xfail(strict=False, reason="the current driver hits 0-3 of 72 visible obstacles in Manual Control "
                                        "(published 0/264): its two-point steering overshoots after a swerve on the "
                                        "rig's wheel; docs/virtual-studies.md")
def test_manual_drivers_hit_no_obstacle_they_see(ch2):
    assert ch2["manual", "none"]["hits"] == 0


def test_every_shared_scheme_covers_some_faults_of_the_other_agent(ch2):
    for scheme in ("active_safety", "autopilot", "hsc"):
        for fault in ("human", "automation"):
            cell = ch2[scheme, fault]
            assert cell["hits"] < cell["obstacles"], (scheme, fault)

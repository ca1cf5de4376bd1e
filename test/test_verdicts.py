"""rlfj_sim.verdicts: the plants the bounds' commands choose, their verdicts over processes."""
from __future__ import annotations

import argparse
from functools import partial

import pytest

from rlfj_sim.startup_bound import start_verdict
from rlfj_sim.verdicts import (add_plant_arguments, chosen_plants, counted_verdicts,
                               plant_verdicts)

from conftest import CONFIG


def _args(*argv):
    ap = argparse.ArgumentParser()
    add_plant_arguments(ap)
    return ap.parse_args(['--config', str(CONFIG / 'robust.yaml'), *argv])


def test_only_chooses_the_named_plants_in_the_order_of_the_box():
    _, _, plants = chosen_plants(_args('--only', 'corner++++++--,nominal,random#03'), 'test')
    assert [name for name, _, _ in plants] == ['nominal', 'random#03', 'corner++++++--']
    heavy = plants[2][1]
    assert heavy['link_mass_kg'] == [1.5] and heavy['K1_Nm_per_rad'] == [5.0]


def test_an_unknown_name_is_refused_with_the_names_there_are(capsys):
    assert chosen_plants(_args('--only', 'nominal,corner+'), 'test') is None
    err = capsys.readouterr().err
    assert 'no plant named corner+' in err and 'random#00' in err


def test_verdicts_over_two_processes_are_those_of_one_in_the_same_order():
    _, cp, plants = chosen_plants(_args('--only', 'nominal,random#03'), 'test')
    verdict = partial(start_verdict, cp=cp)
    one = list(plant_verdicts(verdict, plants, workers=1))
    two = list(plant_verdicts(verdict, plants, workers=2))
    assert [(v.low, v.peak) for v in two] == [(v.low, v.peak) for v in one]
    assert one[0].low < one[1].low            # random#03 (m x1.4, L x1.4) needs more


def test_counts_name_the_plants_shown_impossible():
    pp, cp, plants = chosen_plants(_args('--only', 'nominal'), 'test')
    weak = dict(pp, torque_limit_Nm=[4.0, 4.0])   # its lower bound: 4.28 N m
    plants = plants + [('nominal@4Nm', weak, None)]
    counts, impossible, limit = counted_verdicts(partial(start_verdict, cp=cp), plants, 2)
    assert limit == pytest.approx(4.0)
    assert impossible == ['nominal@4Nm']
    assert counts == ('1 shown feasible (an input found), 1 shown impossible (nominal@4Nm), '
                      '0 undecided')

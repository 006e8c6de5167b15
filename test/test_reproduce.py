# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
The paper reproduction, shortened: results.json schema, the key claims, the outputs.

Case 1 runs in full (28 s: the drift starts at 15 s), Case 2 for 40 s instead of 70 s; the
control scenarios in full. About 15 s on a quiet 2-core machine.
"""

import json
import math
import os
import subprocess
import sys

from cdr_sim import bench, montecarlo, plots
from cdr_sim import reproduce as R
import pytest


@pytest.fixture(scope='module')
def reproduction(tmp_path_factory):
    out = tmp_path_factory.mktemp('reproduce')
    results = R.reproduce(str(out), plots=True, case_durations={'case2': 40.0},
                          verbose=False)
    return out, results


def _load(out):
    def refuse(name):
        raise ValueError(f'non-JSON constant {name} in results.json')
    with open(os.path.join(out, 'results.json'), encoding='utf-8') as f:
        return json.load(f, parse_constant=refuse)


def _is_number_or_null(value):
    return value is None or (isinstance(value, float) and math.isfinite(value))


def test_results_json_has_exactly_the_contract_keys(reproduction):
    out, _ = reproduction
    data = _load(out)
    assert set(data) == {'case1', 'case2', 'control', 'paper', 'settings'}
    assert set(data['case1']) == {'LOS', 'ELOS', 'ALOS', 'FLOS'}
    assert set(data['case2']) == {'LOS', 'ELOS', 'ALOS', 'FLOS'}
    for law in ('LOS', 'ELOS', 'ALOS', 'FLOS'):
        assert set(data['case1'][law]) == set(R.CASE1_KEYS)
        assert set(data['case2'][law]) == set(R.CASE2_KEYS)
        assert set(data['paper']['case1'][law]) == set(R.CASE1_KEYS)
        assert set(data['paper']['case2'][law]) == set(R.CASE2_KEYS)
        for row in (data['case1'][law], data['case2'][law]):
            assert all(_is_number_or_null(v) for v in row.values()), row
    assert set(data['control']) == {'second_order', 'speed', 'yaw_ground', 'yaw_water'}
    for scenario, rows in data['control'].items():
        assert set(rows) == {'ASMIBC', 'ASMIBC_NO_ADAPT', 'IBC', 'SMC', 'PID'}
        for law, row in rows.items():
            assert set(row) == set(R.CONTROL_KEYS)
            assert isinstance(row['bound_exceeded'], bool)
            assert row['bound_exceeded'] == (row['max_abs_state'] > row['bound'])
            assert all(_is_number_or_null(row[k]) for k in R.CONTROL_KEYS
                       if k != 'bound_exceeded')


def test_paper_values_are_typed_in_as_the_tables_print_them(reproduction):
    out, _ = reproduction
    paper = _load(out)['paper']
    # a few cells of each table, in SI units, overshoot as a fraction, NAN as null
    assert paper['case1']['FLOS']['t_converge_0_15'] == 3.72
    assert paper['case1']['LOS']['t_converge_15_28'] is None
    assert paper['case1']['ELOS']['overshoot_0_15'] == pytest.approx(1.9666)
    assert paper['case1']['ALOS']['t_yaw_0_15'] == pytest.approx(10.636)
    assert paper['case2']['FLOS']['std_ye'] == pytest.approx(0.278)
    assert paper['case2']['ELOS']['t_converge_0_15'] == pytest.approx(11.286)
    assert paper['case2']['ALOS']['max_ye_0_15'] == pytest.approx(0.7443)


def test_settings_record_what_is_needed_to_repeat_the_run(reproduction):
    out, _ = reproduction
    settings = _load(out)['settings']
    for name in ('case1', 'case2', 'second_order', 'speed', 'yaw_ground', 'yaw_water'):
        assert name in settings['scenarios'] and name in settings['seeds']
    assert settings['scenarios']['case2']['duration'] == 40.0
    assert settings['guidance']['laws']['FLOS']['exponent'] == 0.5
    assert settings['guidance']['laws']['ALOS']['gamma'] == 0.3
    assert settings['guidance']['common']['lookahead'] == 2.0
    gains = settings['controllers']['control_scenarios']['yaw_ground']['ASMIBC']
    assert gains['k1'] > 0 and gains['gamma'] > 0
    assert gains['adaptive'] is True
    assert settings['controllers']['control_scenarios']['yaw_ground']['ASMIBC_NO_ADAPT'][
        'adaptive'] is False
    assert settings['plant']['water']['m1'] > settings['plant']['ground']['m1']
    assert settings['timing'] == {'plant_dt': 0.001, 'control_period': 0.001}


def test_key_claims_hold(reproduction):
    out, results = reproduction
    data = _load(out)
    c1 = data['case1']
    # LOS keeps the drift offset near 0.5 m; FLOS (and ALOS, ELOS) remove it
    assert c1['LOS']['max_ye_15_28'] == pytest.approx(0.5, abs=0.05)
    assert c1['LOS']['t_converge_15_28'] is None
    for law in ('FLOS', 'ALOS', 'ELOS'):
        assert c1[law]['t_converge_15_28'] is not None, law
    assert c1['FLOS']['t_converge_15_28'] < c1['ALOS']['t_converge_15_28']
    # ASMIBC never exceeds a bound in any control scenario
    for scenario, rows in data['control'].items():
        assert rows['ASMIBC']['bound_exceeded'] is False, scenario
        assert rows['ASMIBC']['max_abs_state'] < rows['ASMIBC']['bound']
    claims = {c['claim']: c['holds'] for c in results['_claims']}
    assert claims['ASMIBC never exceeds a bound in any control scenario']
    assert any(k.startswith('LOS keeps a cross-track offset') and v for k, v in claims.items())


def test_markdown_and_figures_are_written(reproduction):
    out, results = reproduction
    with open(os.path.join(out, 'results.md'), encoding='utf-8') as f:
        md = f.read()
    assert '| metric | LOS ours | LOS paper |' in md
    assert '## Choices the paper leaves open' in md and '## Reading' in md
    assert 'FLOS exponent p' in md and 'Case 2 hexagon' in md
    figures = results['_paths']['figures']
    assert len(figures) == 14
    assert sorted(figures) == [f'fig{n:02d}' for n in range(6, 20)]
    for name in figures.values():
        path = os.path.join(out, name)
        with open(path, 'rb') as f:
            assert f.read(8) == b'\x89PNG\r\n\x1a\n', name
        assert os.path.getsize(path) > 10000, name
        assert f']({name})' in md


def test_publish_copies_without_broken_links(reproduction, tmp_path):
    out, _ = reproduction
    docs = tmp_path / 'docs'
    written = R.publish(str(out), str(docs), figures=('fig08_case1_ye.png', 'nothing.png'))
    assert written == ['fig08_case1_ye.png', 'results.json', 'results.md']
    with open(docs / 'results.md', encoding='utf-8') as f:
        md = f.read()
    assert '](fig08_case1_ye.png)' in md
    assert '](fig06_case1_paths.png)' not in md and 'fig06_case1_paths.png' in md


def test_monte_carlo_study_is_reproducible_and_summarised(tmp_path):
    a = montecarlo.run_study(3, jobs=1, duration=8.0)
    b = montecarlo.run_study(3, jobs=2, duration=8.0)

    def figures(study):
        return {law: [{k: v for k, v in r.items() if k != 'cpu_time'} for r in runs]
                for law, runs in study['runs'].items()}
    # the same per-run figures, in or out of process
    assert figures(a) == figures(b)
    assert all(r['cpu_time'] > 0.0 for runs in a['runs'].values() for r in runs)
    for law in montecarlo.LAWS:
        s = a['summary'][law]
        assert s['runs'] == 3 and s['errors'] == 0
        assert 0 <= s['completed'] <= 3
        assert set(montecarlo.FIGURES) <= set(s)
        assert s['ye_p95']['n'] == 3
    assert a['settings']['total_runs'] == 12
    md = montecarlo.markdown(a)
    assert '| FLOS |' in md and 'not met' in md
    name = plots.montecarlo_figure(a, str(tmp_path))
    with open(tmp_path / name, 'rb') as f:
        assert f.read(8) == b'\x89PNG\r\n\x1a\n'
    # a saved study can be reported again without running it
    montecarlo.write_json(str(tmp_path / 'mc.json'), a)
    out = tmp_path / 'again'
    again = R.reproduce(str(out), plots=False, mc_study=str(tmp_path / 'mc.json'),
                        case_durations={'case1': 2.0, 'case2': 2.0},
                        control_duration_scale=0.05, verbose=False)
    assert again['settings']['monte_carlo']['runs_per_law'] == 3
    with open(out / 'results.md', encoding='utf-8') as f:
        assert '## Monte Carlo (beyond the paper)' in f.read()
    # missions differ per index, and depend on the seed
    m0, m1 = montecarlo.random_mission(0), montecarlo.random_mission(1)
    assert m0.waypoints != m1.waypoints
    assert montecarlo.random_mission(0, seed=5).waypoints != m0.waypoints
    assert montecarlo.random_mission(0).waypoints == m0.waypoints


def test_bench_prints_every_figure():
    fig = bench.run(number=200, repeat=1, loop_repeat=1, loop_duration=1.0)
    text = bench.report(fig)
    assert set(fig['guidance_us']) == {'FLOS', 'LOS', 'ALOS', 'ELOS'}
    assert set(fig['controller_us']['yaw']) == {'ASMIBC', 'ASMIBC_NO_ADAPT', 'IBC', 'SMC',
                                                'PID'}
    assert fig['onboard_step_us'] > 0 and fig['plant_step_us'] > 0
    for key in ('machine:', 'full onboard step', 'plant step', 'case1_1khz'):
        assert key in text


def test_command_line(tmp_path, repo_root):
    env = dict(os.environ, PYTHONPATH=repo_root + os.pathsep + os.environ.get('PYTHONPATH', ''))
    done = subprocess.run([sys.executable, '-m', 'cdr_sim.reproduce', '--help'], cwd=repo_root,
                          env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0
    assert '--monte-carlo' in done.stdout and '--jobs' in done.stdout
    done = subprocess.run([sys.executable, '-m', 'cdr_sim.reproduce', '--monte-carlo', '-1'],
                          cwd=repo_root, env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    script = os.path.join(repo_root, 'scripts', 'reproduce.sh')
    assert os.access(script, os.X_OK)
    assert subprocess.run(['bash', '-n', script]).returncode == 0

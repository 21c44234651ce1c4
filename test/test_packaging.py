"""Packaging checks: package.xml, console scripts, the pip and colcon layouts.

`ros2 run muscle_ros <exe>` resolves <prefix of muscle_ros in the ament
index>/lib/muscle_ros/<exe>. colcon produces that layout from setup.cfg;
`make setup` builds the same thing in .venv for the pip install. These tests
check both (the colcon one is slow: `make soak`).
"""

import ast
import re
import importlib
import importlib.metadata
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PKG = 'muscle_ros'

EXEC_DEPENDS = {
    'rclpy', 'std_msgs', 'sensor_msgs', 'rosgraph_msgs',
    'python3-numpy', 'python3-scipy', 'python3-yaml', 'python3-matplotlib',
    'python3-rosbags-pip',
}
TEST_DEPENDS = {'python3-pytest'}


def _setup_py_literal(name):
    """The literal value assigned to `name` (or passed as keyword) in setup.py."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(
                getattr(t, 'id', None) == name for t in node.targets):
            return ast.literal_eval(node.value)
        if isinstance(node, ast.keyword) and node.arg == name:
            try:
                return ast.literal_eval(node.value)
            except ValueError:
                continue
    raise LookupError(name + ' not found in setup.py')


def _console_scripts():
    """[(exe, module, function)] from setup.py's console_scripts list."""
    out = []
    for spec in _setup_py_literal('console_scripts'):
        exe, target = (s.strip() for s in spec.split('=', 1))
        module, func = target.split(':')
        out.append((exe, module, func))
    return out


CONSOLE_SCRIPTS = _console_scripts()
EXES = [exe for exe, _, _ in CONSOLE_SCRIPTS]


@pytest.fixture(scope='module')
def manifest():
    root = ET.parse(REPO / 'package.xml').getroot()
    return root


def _texts(root, tag):
    return {e.text.strip() for e in root.findall(tag)}


def test_package_xml_format_3(manifest):
    assert manifest.tag == 'package'
    assert manifest.get('format') == '3'
    assert manifest.findtext('name') == PKG
    assert manifest.findtext('license') == 'Apache-2.0'
    assert manifest.findtext('description').strip()
    maint = manifest.find('maintainer')
    assert maint is not None and maint.get('email') and maint.text.strip()
    assert manifest.findtext('export/build_type') == 'ament_python'


def test_package_xml_dependencies(manifest):
    assert EXEC_DEPENDS <= _texts(manifest, 'exec_depend')
    assert TEST_DEPENDS <= _texts(manifest, 'test_depend')


def test_versions_agree(manifest):
    assert manifest.findtext('version') == _setup_py_literal('version') == '0.1.0'


def test_console_scripts_expected():
    """One executable per node kind whose record has one (the target runs inside the
    conductor's process), each the block node's entry point of that kind: setup.py cannot
    import the records (numpy) at build time, so its list is checked against them."""
    from muscle_ros.nodes.block_node import executables
    kinds = [(exe, m, f) for exe, m, f in CONSOLE_SCRIPTS if m == 'muscle_ros.nodes.block_node']
    assert sorted(kinds) == sorted((k, 'muscle_ros.nodes.block_node', k) for k in executables())
    assert 'target' not in EXES
    assert set(EXES) - {k for k, _, _ in kinds} == {'muscle-ros', 'conductor', 'recorder',
                                                    'graph', 'bringup'}


@pytest.mark.parametrize('exe,module,func', CONSOLE_SCRIPTS,
                         ids=[exe for exe, _, _ in CONSOLE_SCRIPTS])
def test_console_script_resolves(exe, module, func):
    mod = importlib.import_module(module)
    assert callable(getattr(mod, func, None)), f'{exe}: {module}.{func} is not callable'


@pytest.mark.parametrize('exe', EXES)
def test_every_executable_answers_help(exe):
    """`ros2 run muscle_ros EXE --help` (the make setup wrapper in lib/muscle_ros, else
    pip's script) prints its usage and exits 0, starting no node: the conductor used to
    start one that died after run.discovery_timeout_s with a traceback."""
    path = Path(sys.prefix) / 'lib' / PKG / exe
    if not path.exists():
        path = Path(sys.prefix) / 'bin' / exe
    result = subprocess.run([str(path), '--help'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith('usage:'), result.stdout
    assert 'Traceback' not in result.stderr, result.stderr


def test_installed_entry_points_match_setup_py():
    """The installed metadata is not stale (make setup re-runs pip on change)."""
    try:
        dist = importlib.metadata.distribution(PKG)
    except importlib.metadata.PackageNotFoundError:
        pytest.skip(PKG + ' is not installed in this interpreter (run make setup)')
    installed = {e.name: e.value for e in dist.entry_points
                 if e.group == 'console_scripts'}
    assert installed == {exe: f'{m}:{f}' for exe, m, f in CONSOLE_SCRIPTS}


def test_setup_cfg_ament_layout():
    import configparser
    cfg = configparser.ConfigParser(interpolation=None)
    cfg.read(REPO / 'setup.cfg')
    assert cfg['develop']['script_dir'] == '$base/lib/' + PKG
    assert cfg['install']['install_scripts'] == '$base/lib/' + PKG


def _require_repo_venv():
    venv = REPO / '.venv'
    if not venv.is_dir() or Path(sys.prefix).resolve() != venv.resolve():
        pytest.skip('not running from the repo .venv (use make test)')
    return Path(sys.prefix)


@pytest.mark.parametrize('exe', EXES)
def test_pip_layout_lib_exe(exe):
    """`make setup` links every console script into .venv/lib/muscle_ros."""
    prefix = _require_repo_venv()
    path = prefix / 'lib' / PKG / exe
    assert path.exists(), f'{path} missing: run make setup'
    assert os.access(path, os.X_OK)
    shebang = path.read_text().splitlines()[0]
    assert shebang.startswith('#!')
    interp = shebang[2:].split()[0]
    assert os.access(interp, os.X_OK), f'{path}: bad interpreter {interp}'


def test_pip_layout_ament_index():
    prefix = _require_repo_venv()
    from ament_index_python.packages import (
        get_package_prefix, get_package_share_directory)
    assert (prefix / 'share/ament_index/resource_index/packages' / PKG).is_file()
    assert (prefix / 'share' / PKG / 'package.xml').is_file()
    env = os.environ.get('AMENT_PREFIX_PATH', '')
    if str(prefix) not in env.split(os.pathsep):
        pytest.skip('AMENT_PREFIX_PATH does not contain the venv: ' + env)
    assert Path(get_package_prefix(PKG)) == prefix
    assert Path(get_package_share_directory(PKG)) == prefix / 'share' / PKG


def _find_colcon():
    for cand in (os.environ.get('MUSCLE_ROS_COLCON'),
                 str(REPO / '.venv-colcon' / 'bin' / 'colcon'),
                 shutil.which('colcon')):
        if cand and os.access(cand, os.X_OK):
            return Path(cand)
    return None


def _interpreter(script):
    return script.read_text().splitlines()[0][2:].split()[0]


@pytest.mark.slow
def test_colcon_build_layout(tmp_path, other_python_env):
    """colcon build (no symlink install) gives the ros2-run layout."""
    colcon = _find_colcon()
    if colcon is None:
        pytest.skip('colcon not found (make colcon-venv, or set MUSCLE_ROS_COLCON)')
    colcon_py = _interpreter(colcon)
    env = other_python_env
    env.pop('AMENT_PREFIX_PATH', None)
    install = tmp_path / 'install'
    cmd = [str(colcon), '--log-base', str(tmp_path / 'log'), 'build',
           '--base-paths', str(REPO), '--packages-select', PKG,
           '--build-base', str(tmp_path / 'build'), '--install-base', str(install),
           '--event-handlers', 'console_direct+']
    res = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-4000:]

    prefix = install / PKG
    for exe in EXES:
        path = prefix / 'lib' / PKG / exe
        assert path.is_file() and os.access(path, os.X_OK), f'{path} missing'
        # colcon builds with its own interpreter, which becomes the shebang.
        assert _interpreter(path) == colcon_py
    assert (prefix / 'share/ament_index/resource_index/packages' / PKG).is_file()
    assert (prefix / 'share' / PKG / 'package.xml').is_file()
    for conf in (REPO / 'config').glob('*.yaml'):
        assert (prefix / 'share' / PKG / 'config' / conf.name).is_file()
    site = next(prefix.glob('lib/python3*/site-packages'))
    for data in (REPO / PKG / 'models' / 'data').glob('*.json'):
        assert (site / PKG / 'models' / 'data' / data.name).is_file()

    # Emulate `ros2 run muscle_ros muscle-ros --help` in the colcon layout.
    run_env = dict(env)
    run_env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        [str(prefix), str(Path(colcon_py).parent.parent)])
    run_env['PYTHONPATH'] = os.pathsep.join(
        [str(site)] + ([run_env['PYTHONPATH']] if run_env.get('PYTHONPATH') else []))
    lookup = (
        'import os, subprocess, sys\n'
        'from ament_index_python.packages import get_package_prefix\n'
        f'exe = os.path.join(get_package_prefix({PKG!r}), "lib", {PKG!r}, "muscle-ros")\n'
        'print(exe, flush=True)\n'
        'sys.exit(subprocess.call([exe, "--help"]))\n')
    res = subprocess.run([colcon_py, '-c', lookup], env=run_env, capture_output=True,
                         text=True, timeout=120, start_new_session=True)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-4000:]
    assert res.stdout.splitlines()[0] == str(prefix / 'lib' / PKG / 'muscle-ros')


# ------------------------------------------------------------------ the public API

def test_public_api_names_resolve_without_rclpy_at_import():
    """Every name of muscle_ros.__all__ resolves; `import muscle_ros` alone loads
    neither rclpy nor numpy (the names load on first use)."""
    code = ("import sys, muscle_ros; heavy = sorted({m.split('.')[0] for m in sys.modules} "
            "& {'rclpy', 'numpy'}); "
            "missing = [n for n in muscle_ros.__all__ if getattr(muscle_ros, n, None) is None]; "
            "print(heavy, missing)")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[] []'


def test_public_api_names_what_the_examples_use():
    import muscle_ros
    assert {'load', 'resolve', 'Topology', 'simulate', 'Port', 'BlockNode', 'spin',
            'ControlModel', 'SpindleII', 'EyePlant'} <= set(muscle_ros.__all__)
    with pytest.raises(AttributeError):
        muscle_ros.no_such_name


def _muscle_ros_imports(path):
    """(line, module) of every import of muscle_ros or one of its modules in ``path``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith(PKG)]
        elif isinstance(node, ast.ImportFrom) and (node.module or '').startswith(PKG):
            out.append((node.lineno, node.module))
    return out


def test_examples_import_only_the_top_level_package():
    sources = sorted((REPO / 'examples').rglob('*.py'))
    assert sources
    imports = {f'{p.relative_to(REPO)}:{line}': module
               for p in sources for line, module in _muscle_ros_imports(p)}
    assert imports and set(imports.values()) == {PKG}, imports


def _readme_python():
    return re.findall(r"```python\n(.*?)```", (REPO / 'README.md').read_text(), re.S)


def test_readme_python_runs_offline():
    """The first Python snippet of README.md: load and simulate the paper preset."""
    scope = {}
    exec(_readme_python()[0], scope)
    config = scope['config']
    assert len(scope['theta']) == config.steps + 1 and scope['theta'][0] == 0.0


def test_readme_controller_is_a_block_of_the_contract():
    """The controller of README.md, without its spin(), in the CNS slot of the offline loop."""
    import muscle_ros
    code = _readme_python()[1]
    scope = {}
    exec(code[:code.index('spin(lambda')], scope)
    config = muscle_ros.load(REPO / 'config/oculomotor.yaml')
    blocks = [n.block for n in muscle_ros.Topology(config).nodes if n.name != 'cns']
    trace = muscle_ros.run_blocks([*blocks, scope['Tonic'](config)], 10, config.dt)
    for m in config.muscles:
        assert trace[muscle_ros.muscle_topics(m['name'])['alpha']] == [60.0] * 11

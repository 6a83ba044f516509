# Copyright 2026 silpose_ros developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
``python -m silpose_ros.tools.build_tf2_msgs [DEST]``: tf2_msgs/TFMessage for a pip install.

``tf2_msgs`` is not on PyPI, but the ROS build tools that the ``ros-jazzy-*`` wheels bring are:
rosidl's C, type-support (C, introspection, Fast DDS) and Python generators. This runs them on
``TFMessage`` (the one type camera_sync and the estimator publish), compiles the six libraries and
three Python extensions with the C/C++ compiler (``CC`` / ``CXX``, default gcc / g++), and lays out
an importable ``tf2_msgs`` package in DEST (default: the environment's site-packages). The result
is the type ROS builds from the same definition: DDS type ``tf2_msgs::msg::dds_::TFMessage_``,
type hash ``RIHS01_e369d0f0...``, the same CDR bytes, so tf2 listeners of a ROS install read it.

The package preloads its libraries (``ctypes``, by soname), so only DEST has to be on the Python
path. About two seconds here (generation 0.5 s, compilation 1.5 s).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time


PACKAGE = 'tf2_msgs'
# What rosidl_adapter makes of tf2_msgs/msg/TFMessage.msg ("geometry_msgs/TransformStamped[]
# transforms"), so that no msg -> idl translation (and its catkin_pkg) is needed.
TF_MESSAGE_IDL = """\
// generated from rosidl_adapter/resource/msg.idl.em
// with input from tf2_msgs/msg/TFMessage.msg
// generated code does not contain a copyright notice

#include "geometry_msgs/msg/TransformStamped.idl"

module tf2_msgs {
  module msg {
    struct TFMessage {
      sequence<geometry_msgs::msg::TransformStamped> transforms;
    };
  };
};
"""
# (library, generated sources, links), in load order
LIBRARIES = (
    ('rosidl_generator_c', 'c/msg/detail/*.c', [
        'rosidl_runtime_c', 'rcutils', 'geometry_msgs__rosidl_generator_c',
        'std_msgs__rosidl_generator_c', 'builtin_interfaces__rosidl_generator_c']),
    ('rosidl_typesupport_introspection_c', 'intro_c/msg/detail/*.c', [
        '@rosidl_generator_c', 'rosidl_typesupport_introspection_c',
        'geometry_msgs__rosidl_typesupport_introspection_c', 'rosidl_runtime_c']),
    ('rosidl_typesupport_fastrtps_c', 'fastrtps_c/msg/detail/*.cpp', [
        '@rosidl_generator_c', 'rosidl_typesupport_fastrtps_c', 'rosidl_typesupport_fastrtps_cpp',
        'fastcdr', 'rmw', 'rosidl_runtime_c', 'geometry_msgs__rosidl_typesupport_fastrtps_c',
        'geometry_msgs__rosidl_generator_c', 'rcutils']),
    ('rosidl_typesupport_c', 'ts_c/msg/*.cpp', [
        '@rosidl_generator_c', 'rosidl_typesupport_c', 'rosidl_runtime_c', 'rcpputils',
        'rcutils']),
    ('rosidl_generator_py', 'py/msg/_tf_message_s.c', [
        '@rosidl_generator_c', 'geometry_msgs__rosidl_generator_py',
        'geometry_msgs__rosidl_generator_c', 'rosidl_runtime_c']),
)
TYPESUPPORTS = ('c', 'introspection_c', 'fastrtps_c')
GENERATORS = (
    ('c', 'rosidl_generator_c.cli', 'GenerateC'),
    ('ts_c', 'rosidl_typesupport_c.cli', 'GenerateCTypesupport'),
    ('intro_c', 'rosidl_typesupport_introspection_c.cli', 'GenerateIntrospectionCTypesupport'),
    ('fastrtps_c', 'rosidl_typesupport_fastrtps_c.cli', 'GenerateFastRTPSCTypesupport'),
    ('py', 'rosidl_generator_py.cli', 'GeneratePython'),
)
INIT_PY = '''\
"""tf2_msgs (TFMessage only), built by silpose_ros.tools.build_tf2_msgs."""

import ctypes as _ctypes
import os as _os

# rosidl_typesupport_c dlopens the type support libraries by name: load them first, so that
# the loaded ones are found without LD_LIBRARY_PATH.
for _name in {names!r}:
    _ctypes.CDLL(_os.path.join(_os.path.dirname(__file__), _name), mode=_ctypes.RTLD_GLOBAL)
'''


class BuildError(RuntimeError):
    pass


def _generate(work: Path, share: Path) -> Path:
    import importlib

    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)  # where the generators' templates are
    idl_dir = work / 'idl'
    (idl_dir / 'msg').mkdir(parents=True)
    (idl_dir / 'msg' / 'TFMessage.idl').write_text(TF_MESSAGE_IDL)
    gen = work / 'gen'
    for out, module, cls in GENERATORS:
        try:
            generator = getattr(importlib.import_module(module), cls)(out)
        except (ImportError, AttributeError) as err:
            raise BuildError(f'rosidl generator {module}.{cls} is not installed ({err})') from None
        generator.generate(PACKAGE, [f'{idl_dir}:msg/TFMessage.idl'], [str(share)], gen / out)
    return gen


def _compile(cmd: list[str]) -> None:
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise BuildError(f'{" ".join(cmd[:1])} failed:\n{done.stderr[-4000:]}')


def build(dest: str | os.PathLike, prefix: str | os.PathLike = sys.prefix) -> Path:
    """
    Build the ``tf2_msgs`` package into ``dest`` (replacing one there); return its folder.

    ``prefix`` is the environment whose ROS packages (headers in include/, libraries in lib/,
    interfaces in share/) it builds against. BuildError says what is missing.
    """
    import numpy

    prefix, dest = Path(prefix), Path(dest)
    cc, cxx = os.environ.get('CC', 'gcc'), os.environ.get('CXX', 'g++')
    for tool in (cc, cxx):
        if shutil.which(tool) is None:
            raise BuildError(f'no compiler {tool!r} (set CC / CXX)')
    if not (prefix / 'include' / 'geometry_msgs').is_dir():
        raise BuildError(f'{prefix}: no geometry_msgs headers (install ros-jazzy-geometry-msgs)')
    with tempfile.TemporaryDirectory(prefix='tf2_msgs_build_') as tmp:
        work = Path(tmp)
        gen = _generate(work, prefix / 'share')
        inc = work / 'include' / PACKAGE
        for part in ('c', 'intro_c', 'fastrtps_c'):
            shutil.copytree(gen / part / 'msg', inc / 'msg', dirs_exist_ok=True)
        flags = ['-O2', '-fPIC', '-shared', f'-I{work / "include"}', f'-I{prefix / "include"}']
        flags += [f'-I{d}' for d in sorted((prefix / 'include').iterdir()) if d.is_dir()]
        flags += [f'-I{sysconfig.get_paths()["include"]}', f'-I{numpy.get_include()}']
        out = work / PACKAGE
        (out / 'msg').mkdir(parents=True)
        links = ['-L', str(out), '-L', str(prefix / 'lib'), '-Wl,-rpath,$ORIGIN',
                 f'-Wl,-rpath,{prefix / "lib"}']
        names = []
        for lib, sources, deps in LIBRARIES:
            name = f'lib{PACKAGE}__{lib}.so'
            srcs = sorted(str(p) for p in gen.glob(sources))
            compiler = [cxx, '-std=c++17'] if sources.endswith('.cpp') else [cc]
            libs = [f'-l{PACKAGE}__{d[1:]}' if d.startswith('@') else f'-l{d}' for d in deps]
            _compile(compiler + flags + srcs + ['-o', str(out / name), f'-Wl,-soname,{name}']
                     + links + libs)
            names.append(name)
        for ts in TYPESUPPORTS:
            src = gen / 'py' / f'_{PACKAGE}_s.ep.rosidl_typesupport_{ts}.c'
            _compile([cc] + flags + [str(src), '-o',
                                     str(out / f'{PACKAGE}_s__rosidl_typesupport_{ts}.so')]
                     + links + [f'-l{PACKAGE}__rosidl_generator_py',
                                f'-l{PACKAGE}__rosidl_generator_c',
                                f'-l{PACKAGE}__rosidl_typesupport_{ts}', '-lrosidl_runtime_c',
                                '-lrmw', f'-lrosidl_typesupport_{ts}'])
        for py in (gen / 'py' / 'msg').glob('*.py'):
            shutil.copy(py, out / 'msg' / py.name)
        shutil.copy(gen / 'c' / 'msg' / 'TFMessage.json', out / 'msg' / 'TFMessage.json')
        (out / '__init__.py').write_text(INIT_PY.format(names=names))
        dest.mkdir(parents=True, exist_ok=True)
        target = dest / PACKAGE
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(out, target)
    return target


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog='python -m silpose_ros.tools.build_tf2_msgs',
        description='Build tf2_msgs/TFMessage for rclpy from the installed rosidl generators.')
    ap.add_argument('dest', nargs='?', default=sysconfig.get_paths()['purelib'],
                    help='folder to put the tf2_msgs package in (default: site-packages)')
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:
        target = build(args.dest)
    except BuildError as err:
        print(f'build_tf2_msgs: {err}', file=sys.stderr)
        return 1
    print(f'built {target} in {time.perf_counter() - t0:.1f} s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

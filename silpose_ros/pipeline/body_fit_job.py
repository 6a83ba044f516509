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
The body fit that the estimator node runs live and ``silpose fit-body`` runs offline, without ROS.

:class:`SetCollection` is the choice of sets both make: a set needs a person in two cameras and
no camera where the person (its largest blob) touches the image border; the refusals say which
was lacking.
:func:`write_body` writes a fitted avatar file and its URDF. :func:`implausible` judges a fit.

:class:`BodyFitJob` is the live service's job: ``start()`` (the service call) opens a collection,
the estimator's worker ``offer()``s every set, a thread of its own waits for enough sets and runs
:func:`silpose_ros.core.body_fit.fit_body` while estimation goes on, and the worker ``swap()``s
the fitted body into its stage between two sets (``on_set()`` does both). ``status()`` is its
/diagnostics entry.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import threading
import time
from typing import Callable

import numpy as np
from silpose_ros.core.body_fit import BodyFitConfig, BodyFitError, fit_body
from silpose_ros.core.estimator import PoseEstimator
from silpose_ros.pipeline import health

MIN_PIXELS = 20  # a camera sees the person with at least this many silhouette pixels
IDLE, COLLECTING, FITTING = 'idle', 'collecting sets', 'fitting'


def touches_border(mask: np.ndarray) -> bool:
    """Return whether the person, the largest blob of ``mask``, touches the image border."""
    # only the largest: on real footage other blobs at the edges (a bright floor patch, a lamp,
    # studio_4cam_background's cam2 and cam3) are not the person and cut nothing of it
    import cv2

    count, labels, stats, _ = cv2.connectedComponentsWithStats(
        np.asarray(mask, np.uint8), connectivity=8)
    if count < 2:
        return False
    person = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    edges = (labels[0], labels[-1], labels[:, 0], labels[:, -1])
    return any(bool((edge == person).any()) for edge in edges)


class SetCollection:
    """Sets offered for a fit: the usable ones kept, the others counted by why."""

    def __init__(self, cameras):
        self.cameras = list(cameras)
        self.sils: list = []
        self.partly: list = []  # per set cut by a border, the cameras that cut it
        self.empty = 0  # sets without a person in two cameras
        self.looked = 0

    def add(self, sil) -> bool:
        """Judge one set (a mask per camera); keep it if usable and say whether it was."""
        self.looked += 1
        sil = [np.asarray(m) != 0 for m in sil]
        if sum(int(np.count_nonzero(m)) >= MIN_PIXELS for m in sil) < 2:
            self.empty += 1
            return False
        cut = [c for c, m in zip(self.cameras, sil) if touches_border(m)]
        if cut:
            self.partly.append(cut)
            return False
        self.sils.append(sil)
        return True

    def refusal(self, min_sets: int, advice: str) -> str:
        """Return why the sets do not make a fit ('' when at least ``min_sets`` are usable)."""
        if len(self.sils) >= min_sets:
            return ''
        if self.partly and len(self.partly) >= self.empty:
            cams = sorted({c for cut in self.partly for c in cut})
            return (
                f'the person is only partly in view in {len(self.partly)} of {self.looked} sets '
                f'(cut by the image border of camera(s) {", ".join(cams)}); {len(self.sils)} '
                f'usable sets, need at least {min_sets}: {advice}'
            )
        # nobody in any set: most often a background learnt with the person in it (one seated
        # or standing still passes the empty-scene check), which hides them in every set
        hint = ('; none shows a person: was the person in view when the background was learnt?'
                if self.looked and self.empty == self.looked else '')
        return (
            f'too few sets with a person for a body fit: {len(self.sils)} of {self.looked} sets '
            f'usable ({self.empty} without a person in two cameras), need at least {min_sets}'
            + hint
        )


def write_body(result, path, source: str) -> tuple[Path, Path]:
    """Write the fitted avatar file and its URDF beside it; return both paths."""
    path = Path(path).expanduser()
    shape = ', '.join(f'{k} {v:.3f}' for k, v in result.shape.items())
    comment = (f'Fitted by silpose {source} ({len(result.used)} sets): summed residual '
               f'{result.start_residual:.4f} -> {result.residual:.4f}.\nShape: {shape}.\n'
               f'Use with avatar_file: {path} and body_height: 0 (the height '
               f'{result.model.height:.3f} m above).')
    path.parent.mkdir(parents=True, exist_ok=True)
    result.model.save(path, comment=comment)
    urdf = path.with_suffix('.urdf')
    urdf.write_text(result.model.to_urdf())
    return path, urdf


def implausible(result) -> str:
    """Return why a fit that ``fit_body`` accepted is still not used ('' when it is)."""
    if not result.residual < result.start_residual:
        return (f'the summed residual was not lowered ({result.residual:.4f} against '
                f'{result.start_residual:.4f})')
    if result.at_bounds:
        return (f'shape at its bounds ({", ".join(result.at_bounds)}): the person is probably '
                'not the one seen, or not seen whole')
    return ''


@dataclass
class FitSettings:
    """What one live fit does; the node's ``body_fit_*`` parameters."""

    path: str  # the avatar file written; the URDF goes beside it
    sets: int = 16  # sets with the person in view to fit on
    rounds: int = 3
    interval: float = 0.5  # s between the stamps of two sets taken
    timeout: float = 30.0  # s of collection before fitting on what there is (or refusing)

    @classmethod
    def from_values(cls, values: dict) -> 'FitSettings':
        """Return the settings of the node's parameter values ('' file: the default file)."""
        return cls(values['body_fit_file'] or str(default_body_file()), values['body_fit_sets'],
                   values['body_fit_rounds'], values['body_fit_interval'],
                   values['body_fit_timeout'])


def default_body_file() -> Path:
    """Return $ROS_HOME/silpose_ros/fitted_avatar.yaml (ROS_HOME: ~/.ros when unset)."""
    home = os.environ.get('ROS_HOME') or os.path.join('~', '.ros')
    return Path(home).expanduser() / 'silpose_ros' / 'fitted_avatar.yaml'


class BodyFitJob:
    """
    One live body fit at a time, beside the estimation.

    ``log(level, text)`` says what the job does; ``on_fitted(model)`` is called on the job's
    thread when a fitted body is accepted (the node publishes its URDF). The fitted body reaches
    the estimator only through ``swap()``, on the worker's thread, between two sets.
    """

    def __init__(self, rig, log: Callable[[str, str], None],
                 on_fitted: Callable[[object], None] | None = None, advice: str = ''):
        self.rig = rig
        self._log = log
        self._on_fitted = on_fitted or (lambda model: None)
        self._advice = advice or 'call ~/fit_body again while the whole body is in view'
        self._cond = threading.Condition()
        self.state = IDLE
        self.outcome = ''  # the last fit's end, for /diagnostics
        self.level = health.OK
        self.saved: Path | None = None
        self._sets: SetCollection | None = None
        self._last_ns: int | None = None
        self._pending = None  # a fitted model for the worker to take
        self._thread: threading.Thread | None = None
        self._stopping = False

    def start(self, model, config, settings: FitSettings) -> tuple[bool, str]:
        """Open a collection of sets for ``model`` fitted with ``config``; (started, message)."""
        if Path(settings.path).suffix not in ('.yaml', '.yml'):
            return False, f"parameter 'body_fit_file': {settings.path} must end in .yaml"
        with self._cond:
            if self.state != IDLE:
                return False, f'a body fit is running already ({self.state}); wait for its end'
            model = self._pending or model  # a body fitted but not yet swapped in
            self.state, self._settings = COLLECTING, settings
            self._sets, self._last_ns = SetCollection(self.rig.names), None
            fit = BodyFitConfig(rounds=settings.rounds)
            self._thread = threading.Thread(
                target=self._run, args=(model, config, fit), name='body_fit', daemon=True)
            self._thread.start()
        text = (f'body fit started: collecting the next {settings.sets} sets with the whole '
                f'person in view ({settings.interval:g} s apart, at most {settings.timeout:g} s)'
                f', then fitting {settings.rounds} round(s) beside the estimation')
        self._log('info', text)
        return True, text

    def offer(self, ns: int, masks) -> None:
        """Show the job one set (the worker, every set); kept while a collection is open."""
        if self.state != COLLECTING or any(m is None for m in masks):  # full sets only
            return
        with self._cond:
            s = self._sets
            if self.state != COLLECTING or len(s.sils) >= self._settings.sets:
                return
            gap = self._settings.interval * 1e9
            if self._last_ns is not None and 0 <= ns - self._last_ns < gap:
                return
            if s.add(masks):
                self._last_ns = ns
                self._cond.notify_all()

    def swap(self, stage):
        """Put an accepted fitted body into ``stage`` (the worker, between sets); return it."""
        with self._cond:
            model, self._pending = self._pending, None
        if model is not None:
            stage.estimator = PoseEstimator(self.rig, model, stage.config)
        return model

    def on_set(self, stage, ns: int, masks):
        """``swap()`` then ``offer()``: the worker's call before it estimates a set."""
        model = self.swap(stage)
        self.offer(ns, masks)
        return model

    def status(self, name: str) -> health.Status:
        with self._cond:
            state, s = self.state, self._sets
            level, text = self.level, self.outcome or 'no fit asked for (~/fit_body)'
            if state == COLLECTING:
                text = f'collecting sets: {len(s.sils)} of {self._settings.sets}'
            elif state == FITTING:
                text = f'fitting on {len(s.sils)} sets'
            values = [('state', state), ('last outcome', self.outcome or 'none'),
                      ('file', str(self.saved or ''))]
        return health.Status(level, f'{name}: body fit', text, values)

    def stop(self, timeout: float = 5.0) -> None:
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
        if self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout)

    def _collect(self) -> SetCollection:
        st = self._settings
        end = time.monotonic() + st.timeout
        with self._cond:
            while (len(self._sets.sils) < st.sets and not self._stopping
                   and time.monotonic() < end):
                self._cond.wait(min(0.5, max(0.0, end - time.monotonic())))
            self.state = FITTING
            return self._sets

    def _run(self, model, config, fit: BodyFitConfig) -> None:
        try:
            level, text = self._fit(model, config, fit)
        except Exception as exc:  # noqa: BLE001 - a failed fit must not end the node
            level, text = health.ERROR, f'body fit failed: {type(exc).__name__}: {exc}'
        with self._cond:
            self.level, self.outcome, self.state = level, text, IDLE
        self._log('info' if level == health.OK else 'warning', text)

    def _fit(self, model, config, fit: BodyFitConfig) -> tuple[int, str]:
        sets = self._collect()
        if self._stopping:
            return health.WARN, 'body fit refused: the node stopped'
        why = sets.refusal(fit.min_sets, self._advice)
        if why:
            return health.WARN, f'body fit refused, the body is kept: {why}'
        self._log('info', f'body fit: fitting on {len(sets.sils)} sets ({sets.looked} looked at)')
        try:
            result = fit_body(self.rig, model, sets.sils, config, fit,
                              progress=lambda t: self._log('info', f'body fit: {t}'))
        except BodyFitError as exc:
            return health.WARN, f'body fit refused, the body is kept: {exc}'
        why = implausible(result)
        if why:
            return health.WARN, f'body fit refused, the body is kept: {why}'
        with self._cond:
            self._pending = result.model
        shape = ', '.join(f'{k} {v:.3f}' for k, v in result.shape.items())
        text = (f'body fitted on {len(result.used)} sets in {result.seconds:.1f} s: summed '
                f'residual {result.start_residual:.4f} -> {result.residual:.4f}; shape {shape}')
        try:
            yaml_path, urdf = write_body(result, self._settings.path, 'estimator ~/fit_body')
        except OSError as exc:
            self._on_fitted(result.model)
            return health.WARN, f'{text}; in use, but not saved: {exc}'
        with self._cond:
            self.saved = yaml_path
        self._on_fitted(result.model)
        return health.OK, f'{text}; in use, saved to {yaml_path} and {urdf}'

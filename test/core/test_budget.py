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

"""Schedules whose chains cannot run are refused up front, naming nover and what fits."""

from dataclasses import replace

import pytest
from silpose_ros.core.anneal import AnnealConfig
from silpose_ros.core.anneal_kernel import STREAM_BUDGET_BYTES, stream_bytes
from silpose_ros.core.estimator import EstimatorConfig, PoseEstimator
from silpose_ros.pipeline import params


def test_stream_bytes_is_what_the_chains_allocate(model, rig):
    from silpose_ros.core.anneal_kernel import Chains
    from silpose_ros.core.evaluator import SilhouetteEvaluator

    cfg = AnnealConfig(nover=3, nlimit=1)
    ev = SilhouetteEvaluator(rig.at_resolution((80, 60)), model)
    ev.set_observation(list(ev.spans_masks(model.default_pose)))
    starts = [model.default_pose] * 2
    chains = Chains(ev, model.lower, model.upper, model.steps, cfg, starts)
    assert chains._rnds.nbytes == stream_bytes(cfg, model.dof, 2)


def test_a_schedule_beyond_the_budget_is_refused_with_what_fits(model, rig):
    big = EstimatorConfig(anneal=AnnealConfig(nover=10000, nlimit=5))
    with pytest.raises(ValueError, match=r'nover 10000 .* GiB .* use nover <= (\d+)') as err:
        PoseEstimator(rig, model, big)
    most = int(str(err.value).split('use nover <= ')[1].split()[0])
    fits = replace(big, anneal=AnnealConfig(nover=most, nlimit=5))
    assert stream_bytes(fits.anneal, model.dof, fits.restarts + 2) <= STREAM_BUDGET_BYTES
    # the paper's largest schedule (Table 1, nover 50) is far inside it
    EstimatorConfig(anneal=AnnealConfig(nover=50, nlimit=5)).check_budget(model.dof)


def test_the_schema_refuses_it_naming_the_parameter_everywhere():
    assert params.AVATAR_DOF == 22
    # each inside its range, together beyond the budget
    values = params.resolve(params.ESTIMATOR, {'nover': 1000, 'cooling': 0.99})
    with pytest.raises(params.ParameterError, match=r'nover 1000 .* use nover <= \d+'):
        params.estimator_config(values)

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
Who can reach the running nodes: the warning at start when anyone on the LAN can.

ROS 2 discovers peers by multicast on the whole subnet unless told otherwise, and the nodes offer
services that change their state (``~/capture_background``, ``~/reset``, ``set_parameters``). Reads
the environment only (no rclpy), so the launch file and ``silpose run`` can say it before any node
starts.
"""

from __future__ import annotations

import os

# What limits discovery to this host, or off (rmw's ROS_AUTOMATIC_DISCOVERY_RANGE since Iron).
_LIMITED_RANGES = ('LOCALHOST', 'OFF')


def discovery_warning(environ=None) -> str:
    """Return why the nodes are reachable from other hosts, or '' when they are not."""
    env = os.environ if environ is None else environ
    if env.get('ROS_SECURITY_ENABLE', '').lower() == 'true' and (
        env.get('ROS_SECURITY_STRATEGY', '').lower() == 'enforce'
    ):
        return ''
    rng = env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').strip().upper()
    if rng in _LIMITED_RANGES:
        return ''
    if not rng and env.get('ROS_LOCALHOST_ONLY', '') == '1':
        return ''
    domain = env.get('ROS_DOMAIN_ID', '') or '0'
    name = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
    why = f'{name}={rng}' if rng else f'{name} is unset'
    return (
        f'{why}, so discovery spans the local network: any host there in ROS_DOMAIN_ID {domain} '
        'sees these nodes and can call ~/capture_background, ~/reset and set_parameters. For one '
        'host set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; across hosts use a domain ID of your '
        "own and SROS2 (README, 'Security')"
    )


def keep_discovery_local(domain_id: str, environ=None) -> list[str]:
    """
    Keep discovery on this machine unless the user chose otherwise; return what was set.

    For the commands that start their own graph (the demo, the soak benchmark): loopback
    discovery, and ``domain_id`` unless ROS_DOMAIN_ID is set.
    """
    env = os.environ if environ is None else environ
    notes = []
    if not env.get('ROS_AUTOMATIC_DISCOVERY_RANGE') and not env.get('ROS_LOCALHOST_ONLY'):
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        notes.append('ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST')
    if not env.get('ROS_DOMAIN_ID'):
        env['ROS_DOMAIN_ID'] = str(domain_id)
        notes.append(f'ROS_DOMAIN_ID={domain_id}')
    return notes

# Copyright 2026 The auv_nn_control Authors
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

"""The README's parameter tables match the nodes' declared parameters."""

import os

from auv_nn_control.ros.docs import parameter_tables, readme_section

README = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), 'README.md')


def test_readme_parameter_tables_are_current():
    """The tables between the README markers are what ``auv-nn docs`` prints today."""
    with open(README, encoding='utf-8') as f:
        section = readme_section(f.read())
    assert section == parameter_tables().strip('\n'), (
        'README parameter tables are stale: run auv-nn docs --readme README.md')
    for name in ('`k_pd`', '`adaptation.alpha`', '`vehicle`', '`bag_path`', '`scenario`'):
        assert name in section

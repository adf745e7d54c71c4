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

"""
Count the lines of the package sources by kind: code, docstring, comment, blank.

Usage: ``python3 tools/source_lines.py [REV]`` in a checkout; with REV, the files of that
commit (``git show REV:path``), else the working tree.  The files are those of ``git ls-files
'auv_nn_control/*.py' 'auv_sim/*.py'``; docstrings are found with ``ast``, comments with
``tokenize``.
"""

import ast
import io
import subprocess
import sys
import tokenize


def classify(src: str) -> dict:
    """Return the counts of ``total``, ``blank``, ``comment``, ``doc`` and ``code`` lines."""
    doc = set()
    for node in ast.walk(ast.parse(src)):
        body = getattr(node, 'body', None)
        if (isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))
                and body and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            doc.update(range(body[0].lineno, body[0].end_lineno + 1))
    comment = {t.start[0] for t in tokenize.generate_tokens(io.StringIO(src).readline)
               if t.type == tokenize.COMMENT}
    counts = dict.fromkeys(('total', 'blank', 'comment', 'doc', 'code'), 0)
    for i, line in enumerate(src.splitlines(), 1):
        text = line.strip()
        kind = ('blank' if not text else 'doc' if i in doc
                else 'comment' if text.startswith('#') and i in comment else 'code')
        counts['total'] += 1
        counts[kind] += 1
    return counts


def main(argv=None) -> int:
    """Print the counts of the package sources, of the working tree or of a commit."""
    argv = sys.argv[1:] if argv is None else argv
    rev = argv[0] if argv else None
    cmd = ['git', 'ls-tree', '-r', '--name-only', rev] if rev else ['git', 'ls-files']
    names = [n for n in subprocess.check_output(cmd, text=True).split()
             if n.endswith('.py') and n.startswith(('auv_nn_control/', 'auv_sim/'))]
    total = dict.fromkeys(('total', 'blank', 'comment', 'doc', 'code'), 0)
    for name in names:
        src = (subprocess.check_output(['git', 'show', f'{rev}:{name}'], text=True) if rev
               else open(name, encoding='utf-8').read())
        for k, v in classify(src).items():
            total[k] += v
    print(f'{rev or "working tree"}: {len(names)} files, ' +
          ', '.join(f'{k} {v}' for k, v in total.items()))
    return 0


if __name__ == '__main__':
    sys.exit(main())

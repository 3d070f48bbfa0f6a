"""Worker process of the study commands: runs RunSpecs sent as JSON lines on stdin.

Protocol (one JSON object per line): in  ``{spec fields}``;
out ``{"progress": n_beats}`` while running, then ``{"result": RunResult.to_json()}`` or
``{"error": "message"}``. The worker exits at end of input. Anything else that would print to
stdout is redirected to stderr so the protocol stays clean.
"""
from __future__ import annotations

import json
import os
import sys
import traceback


def main() -> int:
    out = os.fdopen(os.dup(sys.stdout.fileno()), 'w', buffering=1)
    sys.stdout = sys.stderr
    from af_hemo_ros.analysis.runner import run_one, spec_from_json

    def emit(obj) -> None:
        out.write(json.dumps(obj) + '\n')
        out.flush()

    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            spec = spec_from_json(json.loads(line))
            result = run_one(spec, progress=lambda n: emit({'progress': int(n)}))
            emit({'result': result.to_json()})
        except Exception as exc:  # reported to the parent, which raises it
            emit({'error': f'{type(exc).__name__}: {exc}', 'traceback': traceback.format_exc()})
    return 0


if __name__ == '__main__':
    sys.exit(main())

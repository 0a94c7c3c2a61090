"""A Ray worker setup hook for the batch tests (``runtime_env={"worker_process_setup_hook":
"batch_faults.install"}``): a task whose input names ``kill_once`` ends its worker process the first
time it runs (a marker file under $BATCH_FAULTS_DIR remembers it), ``kill_always`` every time, as
an out-of-memory kill or a lost node would. Every other task runs as it is."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any


def install() -> None:
    import tracked_ems.batch.runner as runner

    real = runner.run_task
    marks = Path(os.environ["BATCH_FAULTS_DIR"])

    def faulty(task: Any) -> Any:
        name = Path(task.input).name
        if "kill_always" in name:
            os._exit(9)
        if "kill_once" in name:
            mark = marks / f"{name}.attempted"
            if not mark.exists():
                mark.write_text(str(os.getpid()))
                os._exit(9)
        return real(task)

    runner.run_task = faulty

"""``tracked-ems batch``: many replay or evaluate tasks on Ray (tasks, runner, results)."""

"""A job graph's critical path and its wall time on N workers, from per-job times (an estimate).

:func:`simulate` replays run_graph's scheduling (a job starts once its dependencies
have finished, by app/reproduce/graph.priority, on the first free worker) with given
job durations; :func:`critical_path` is the longest chain of durations through the
graph, the wall time no number of workers can beat. scripts/scaling_estimate.py
prints both for a study (docs/cluster.md).
"""

from __future__ import annotations

import heapq

from npst_robot.app.reproduce.graph import priority, topological_waves


def critical_path(graph: dict, seconds: dict) -> tuple[float, list[str]]:
    """(length in seconds, the jobs on it) of the longest dependency chain."""
    finish, via = {}, {}
    for wave in topological_waves(graph):
        for j in wave:
            best = max(graph[j]["deps"], key=lambda d: finish[d], default=None)
            finish[j] = seconds[j] + (finish[best] if best is not None else 0.0)
            via[j] = best
    end = max(finish, key=finish.get)
    path = [end]
    while via[path[-1]] is not None:
        path.append(via[path[-1]])
    return finish[end], path[::-1]


def simulate(graph: dict, seconds: dict, workers: int) -> float:
    """The wall time of the graph on ``workers`` workers, scheduled as run_graph does."""
    order = priority(graph, topological_waves(graph))
    left = {j: len(graph[j]["deps"]) for j in graph}
    children = {j: [] for j in graph}
    for j, job in graph.items():
        for d in job["deps"]:
            children[d].append(j)
    ready = [order[j] for j in graph if not left[j]]
    heapq.heapify(ready)
    running, now, free = [], 0.0, max(1, int(workers))
    while ready or running:
        while ready and free:
            key = heapq.heappop(ready)
            j = key[2]
            heapq.heappush(running, (now + seconds[j], j))
            free -= 1
        now, j = heapq.heappop(running)
        free += 1
        for c in children[j]:
            left[c] -= 1
            if not left[c]:
                heapq.heappush(ready, order[c])
    return now

"""crowdnav's D* Lite protocol written as a plain Python loop, the reference of
``planning.py``.

The same work as ``evaluate(DStarLitePolicy(forecasts, horizon), ...)``, done
the straightforward way: pedestrians and forecasts in dicts and sets, the
blocked cells found by a loop over the forecast, the collisions by a loop over
the pedestrians, one record dict per episode.  It drives the same planner
(:class:`crowdnav.planning.DStarLite`) and gives the same records (the
benchmark checks it), so the difference in speed is the evaluator's
step machinery, not the search.
"""

from crowdnav.planning import DStarLite
from crowdnav.sim import DEFAULT_STEP_CAP


def tables(scene, forecasts):
    """Per step: ``{pedestrian id: cell}`` and, for k = 1..5, the set of cells
    forecast occupied k steps ahead (for the steps the forecasts cover)."""
    people, ahead = {}, {}
    for t in forecasts.steps:
        ids, cells = scene.pedestrians(t)
        people[t] = dict(zip(ids.tolist(), map(tuple, cells.tolist())))
        occupied = forecasts.occupancy(step=t)
        ahead[t] = [set(zip(*(axis.tolist() for axis in layer.nonzero())))
                    for layer in occupied]
    last = forecasts.steps.stop
    if last < scene.n_steps:
        ids, cells = scene.pedestrians(last)
        people[last] = dict(zip(ids.tolist(), map(tuple, cells.tolist())))
    return people, ahead


def run(scene, episodes, walkable, people, ahead, horizon, step_cap=DEFAULT_STEP_CAP):
    """One record dict per episode, the columns of :func:`crowdnav.evaluate.evaluate`."""
    free = walkable.tolist()
    out = []
    for i, e in enumerate(episodes):
        robot, goal, t = tuple(e.start), tuple(e.goal), e.start_step
        planner = DStarLite(walkable, robot, goal)
        blocked, at = set(), robot
        steps = sr = sp = mrp = held = swaps = 0
        reached = robot == goal
        timeout = False
        done = reached
        while not done:
            if robot != at:
                planner.move_start(robot)
                at = robot
            r0, c0 = robot
            now = set()
            for k in range(1, horizon + 1):
                for r, c in ahead[t][k - 1]:
                    if max(abs(r - r0), abs(c - c0)) == k and free[r][c]:
                        now.add((r, c))
            planner.set_blocked(sorted(blocked - now), False)
            planner.set_blocked(sorted(now - blocked), True)
            blocked = now
            planner.compute()
            nxt = planner.next_cell()
            after = robot if nxt is None else nxt
            before_people, t = people[t], t + 1
            steps += 1
            moved = after != robot
            for pid, cell in people[t].items():
                was = before_people.get(pid)
                walked = was is None or was != cell
                if cell == after:
                    if moved:
                        mrp += walked
                        sp += not walked
                    else:
                        sr += walked
                        held += not walked
                if moved and was == after and cell == robot:
                    swaps += 1
            robot = after
            if robot == goal:
                done = reached = True
            elif t >= scene.n_steps - 1:
                done = True
            elif steps >= step_cap:
                done = timeout = True
        out.append({"episode": i, "start_step": e.start_step, "steps": steps,
                    "optimal_steps": e.optimal_steps, "reached": reached, "timeout": timeout,
                    "end_of_recording": done and not reached and not timeout, "SR": sr,
                    "SP": sp, "MRP": mrp, "held": held, "swaps": swaps, "refused_moves": 0})
    return out

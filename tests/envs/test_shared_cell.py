"""The PettingZoo environments of a shared cell (AEC and parallel; two and three arms) pass
PettingZoo's own tests and are the game, unchanged."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo.test import api_test, seed_test

from lvibra.cell.table import TableState
from lvibra.envs import SharedCellEnv
from lvibra.envs.shared_cell import env as make_env
from lvibra.errors import LvibraError, ParameterError
from lvibra.learning.solvers.team_plan import greedy, plan_team
from lvibra.task.game import Team
from tests.conftest import team_for

TABLES = ["P,T;PT,*", "PT,PT;PT,PT", "P,P;P,P", "T,P;*,PT", "*,*;*,P"]


def _team():
    return team_for(2, 2)


def _play(env, choose):
    """Run one episode to its end (dead steps included); returns each agent's sum of
    ``rewards``, each agent's sum of what ``last()`` reported, and the final infos."""
    from_rewards = dict.fromkeys(env.possible_agents, 0.0)
    from_last = dict.fromkeys(env.possible_agents, 0.0)
    final = {}
    for agent in env.agent_iter(10_000):
        obs, reward, terminated, truncated, info = env.last()
        from_last[agent] += reward
        if terminated or truncated:
            final[agent] = info
            env.step(None)
            continue
        env.step(choose(env, agent, obs))
        for a, r in env.rewards.items():
            from_rewards[a] += r
    assert not env.agents
    return from_rewards, from_last, final


def _greedy(env, agent, obs):
    team, state = env.team, env.game_state
    k = env.possible_agents.index(agent)
    return greedy(team, state, k, team.mask(state, k))


@pytest.mark.slow
def test_passes_pettingzoo_api_and_seed_tests():
    team = _team()
    for env in (make_env(team=team), SharedCellEnv(team=team)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for _ in range(5):  # random tables, random allowed actions
                api_test(env, num_cycles=200, verbose_progress=False)
        # The only remark: PettingZoo recommends names like "player_0"; ours are the arms'.
        assert {str(w.message) for w in caught} <= {
            'We recommend agents to be named in the format <descriptor>_<number>, like "player_0"'}
    seed_test(lambda: make_env(team=team), num_cycles=200)
    env = SharedCellEnv(team=team)
    n = team.layout.n_cells
    assert env.possible_agents == ["west", "east"] and env.metadata["name"] == "lvibra_shared_cell_v0"
    assert env.action_space("east") == spaces.Discrete(n + 4)
    space = env.observation_space("west")
    assert space["observation"].shape == (n + 8,) and space["action_mask"].shape == (n + 4,)
    high = space["observation"].high
    assert list(high[:n]) == [3] * n and np.isfinite(high).all()
    assert list(high[n:n + 4]) == list(high[n + 4:]) == [n + 1, team.activities.n - 1, np.float32(env.longest_s), 1]


@pytest.mark.parametrize("table", TABLES)
def test_following_greedy_scores_minus_its_makespan(table):
    team = _team()
    env = SharedCellEnv(team=team, table=table)
    env.reset()
    from_rewards, from_last, final = _play(env, _greedy)
    plan = plan_team(team, TableState.parse(table), "greedy")
    assert plan.done
    for agent in env.possible_agents:
        assert from_rewards[agent] == pytest.approx(-plan.total_s, abs=1e-9)
        assert from_last[agent] == pytest.approx(-plan.total_s, abs=1e-9)
        assert final[agent]["makespan_s"] == plan.total_s and final[agent]["reason"] == ""
        assert final[agent]["start"] == table and TableState.parse(final[agent]["table"]).done
    assert env.terminations == {} and env.truncations == {}  # both took their dead step


def test_masks_are_the_games_and_a_masked_action_is_refused():
    team = _team()
    env = SharedCellEnv(team=team)
    rng = np.random.default_rng(1)
    for table in TABLES[:3]:
        env.reset(options={"table": table})
        while not (env.terminations[env.agent_selection] or env.truncations[env.agent_selection]):
            agent = env.agent_selection
            k = env.possible_agents.index(agent)
            other = env.possible_agents[1 - k]
            mask = env.observe(agent)["action_mask"]
            assert mask.dtype == np.int8 and np.array_equal(mask, team.mask(env.game_state, k).astype(np.int8))
            assert not env.observe(other)["action_mask"].any()
            env.step(int(rng.choice(np.flatnonzero(mask))))
        for agent in env.agents:
            assert not env.observe(agent)["action_mask"].any()  # the episode is over
    env.reset(options={"table": "P,*;*,*"})
    mask = env.observe("west")["action_mask"]
    assert list(mask) == [1, 0, 0, 0, 0, 0, 0, 1]  # move c0 or let east go first
    before = env.game_state
    with pytest.raises(ParameterError, match=r"^action 4 \(assemble\) is not allowed for west now; "
                                             r"allowed: 0 \(move c0\), 7 \(wait\)$"):
        env.step(4)
    with pytest.raises(ParameterError, match=r"^action 8 is outside Discrete\(8\)$"):
        env.step(8)
    with pytest.raises(ParameterError, match=r"^action None is outside"):
        env.step(None)
    assert env.game_state == before and env.agent_selection == "west"  # nothing changed
    env.step(np.int64(0))  # numpy integers are actions too


def _random_episode(env, seed):
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    seen = []

    def choose(env, agent, obs):
        seen.append((agent, obs["observation"].copy(), obs["action_mask"].copy(), dict(env.rewards)))
        return int(rng.choice(np.flatnonzero(obs["action_mask"])))

    _play(env, choose)
    return env.start_table, seen


def test_same_seed_same_episode():
    team = _team()
    a, b = SharedCellEnv(team=team), SharedCellEnv(team=team)
    table_a, seen_a = _random_episode(a, 7)
    table_b, seen_b = _random_episode(b, 7)
    assert table_a == table_b and len(seen_a) == len(seen_b) > 0
    for (agent_a, obs_a, mask_a, rew_a), (agent_b, obs_b, mask_b, rew_b) in zip(seen_a, seen_b):
        assert agent_a == agent_b and rew_a == rew_b
        assert np.array_equal(obs_a, obs_b) and np.array_equal(mask_a, mask_b)
    # The generator carries on between resets, as Gymnasium's does; a seed restarts it.
    def starts(env):
        env.reset(seed=3)
        out = [str(env.start_table)]
        for _ in range(5):
            env.reset()
            out.append(str(env.start_table))
        return out

    run_a, run_b = starts(a), starts(b)
    assert run_a == run_b and len(set(run_a)) > 1
    assert all(not TableState.parse(t).done for t in run_a)


def test_truncation_at_the_decision_limit_and_at_a_deadlock():
    team = _team()
    env = SharedCellEnv(team=team, max_decisions=3)
    assert SharedCellEnv(team=team).max_decisions == 4 * team.layout.step_limit
    env.reset(options={"table": "PT,PT;PT,PT"})
    _, _, final = _play(env, _greedy)
    assert set(final) == {"west", "east"}
    assert final["west"]["reason"] == "stopped after 3 decisions" and final["west"]["decisions"] == 3

    class Stuck:
        """The game, except that east may never do anything: a deadlock at its first turn."""

        def __getattr__(self, name):
            return getattr(team, name)

        def mask(self, state, k):
            return team.mask(state, k) & (k == 0)

        def stop_reason(self, state, decisions, limit):
            return Team.stop_reason(self, state, decisions, limit)  # with this mask

    env = SharedCellEnv(team=Stuck())
    env.reset(options={"table": "P,*;*,P"})
    env.step(0)  # west moves to c0; east is on turn and may do nothing
    assert env.truncations == {"west": True, "east": True} and env.agent_selection == "east"
    assert env.infos["west"]["reason"] == "east can do nothing: every action conflicts with another arm"
    env.step(None)
    env.step(None)
    assert not env.agents
    with pytest.raises(LvibraError, match="call reset"):
        env.step(None)


def test_reset_render_and_bad_parameters():
    team = _team()
    env = SharedCellEnv(team=team, render_mode="ansi")
    env.reset(options={"table": "*,T;*,*"})  # nothing to pack: over at once
    assert env.terminations == {"west": True, "east": True} and env.infos["east"]["makespan_s"] == 0.0
    env.reset(options={"table": TableState.parse("P,*;*,*")})
    assert env.render() == "t 0.000 s | table P,*;*,* | west: at home | east: at home"
    env.step(0)
    assert env.agent_selection == "east"
    env.step(team.wait_action)
    assert env.render().startswith("t 1.073 s | table P,*;*,* | west: at c0 | east: at home")
    assert SharedCellEnv(team=team).render() is None
    with pytest.raises(ParameterError, match=r"^render_mode 'human' is not supported; use None or 'ansi'$"):
        SharedCellEnv(team=team, render_mode="human")
    with pytest.raises(ParameterError, match=r"^max_decisions = -1 must be an integer >= 0"):
        SharedCellEnv(team=team, max_decisions=-1)
    with pytest.raises(ParameterError, match=r"^rows x cols = 3x3 differ from the team's grid 2x2"):
        SharedCellEnv(team=team, rows=3, cols=3)
    with pytest.raises(LvibraError, match="is 1x2 but the grid is 2x2"):
        env.reset(options={"table": "P,T"})


@pytest.mark.slow
def test_three_arms_pass_the_aec_and_parallel_api_tests():
    from pettingzoo.test import parallel_api_test

    from lvibra.envs.shared_parallel import SharedCellParallelEnv

    three = team_for(2, 2, "panda3")
    env = SharedCellEnv(team=three)
    n = three.layout.n_cells
    assert env.possible_agents == ["west", "east", "south"]
    assert env.observation_space("south")["observation"].shape == (n + 12,)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the agent-name remark (see above)
        for _ in range(3):
            api_test(env, num_cycles=200, verbose_progress=False)
        for team in (three, _team()):
            parallel_api_test(SharedCellParallelEnv(team=team), num_cycles=400)


@pytest.mark.parametrize("table", ["P,PT;T,P", "PT,PT;PT,PT"])
def test_the_parallel_form_with_three_arms_scores_minus_greedys_makespan(table):
    from lvibra.envs.shared_parallel import SharedCellParallelEnv

    three = team_for(2, 2, "panda3")
    env = SharedCellParallelEnv(team=three, table=table)
    observations, infos = env.reset()
    assert set(observations) == set(infos) == {"west", "east", "south"}
    total = dict.fromkeys(env.possible_agents, 0.0)
    while env.agents:
        state = env.turns.game_state
        k = three.turn(state)
        on_turn = [a for a, o in observations.items() if o["action_mask"].any()]
        assert on_turn == [three.names[k]]  # one arm decides a step; the others' masks are zeros
        actions = dict.fromkeys(env.agents, 0) | {three.names[k]: greedy(three, state, k, three.mask(state, k))}
        observations, rewards, terminations, truncations, infos = env.step(actions)
        for agent, reward in rewards.items():
            total[agent] += reward
    plan = plan_team(three, TableState.parse(table), "greedy")
    assert plan.done and all(v == pytest.approx(-plan.total_s, abs=1e-9) for v in total.values())
    assert all(terminations.values()) and not any(truncations.values())
    with pytest.raises(LvibraError, match="the episode is over"):
        env.step({})

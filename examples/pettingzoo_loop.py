"""A plain PettingZoo parallel loop with random actions, through the MPE2-style module."""

from marl_sampling.envs import proximity_flight_v0

env = proximity_flight_v0.parallel_env(n_vehicles=2, horizon=50)
observations, infos = env.reset(seed=0)
for i, agent in enumerate(env.possible_agents):  # the random actions too: same returns every run
    env.action_space(agent).seed(i)
returns = dict.fromkeys(env.possible_agents, 0.0)
while env.agents:
    actions = {agent: env.action_space(agent).sample() for agent in env.agents}
    observations, rewards, terminations, truncations, infos = env.step(actions)
    for agent, reward in rewards.items():
        returns[agent] += reward
env.close()
print("returns:", {agent: round(r, 2) for agent, r in returns.items()})

"""The single-agent envs through Gymnasium's registry (the "marl_sampling:" prefix imports the
package that registers the ids, so this works in a fresh interpreter)."""

import gymnasium

env = gymnasium.make("marl_sampling:marl_sampling/QuadrotorWind-v0", task="hover", horizon=100)
print(env.spec.id, "max_episode_steps:", env.spec.max_episode_steps)
observation, info = env.reset(seed=0)
env.action_space.seed(0)  # the random actions too: the same return every run
total, steps, done = 0.0, 0, False
while not done:
    observation, reward, terminated, truncated, info = env.step(env.action_space.sample())
    total += reward
    steps += 1
    done = terminated or truncated
env.close()
print(f"{steps} steps, return {total:.1f}")

"""The generation pipeline: config, expert rollout, open-loop replay, attempts, workers, writer, factory.

Per attempt: ``rollout.run_expert`` (no rendering) -> ``rollout.replay_actions`` in a fresh env
(rendering) -> ``rollout.compare_states`` -> ``attempt.episode_arrays`` -> ``writer`` -> store.
"""

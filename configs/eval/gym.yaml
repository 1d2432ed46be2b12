# env=gym's evaluation: the slow path steps one gymnasium env per copy (about 100x slower
# than the batched ports), so its Monte-Carlo worst-case J uses a sixteenth of the default
# rollouts (64 starts and 64 candidates, 4 rollouts each) and 20 nominal episodes; the
# confidence interval in summary.json says what that costs. Any eval.* override still wins.
episodes: 20
rollouts: 4
starts: 64
candidates: 64

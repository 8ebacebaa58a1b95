"""The paper's agent, and nothing about running it: the networks (state and pixel actors, twin critics), the
replay buffer (sum tree, demo region, n-step returns, HER, the demo-reward rules), the losses as short functions
in the paper's notation (Eqs. 1-6 and the priority of Eq. 5), and the agent that acts and
updates from a batch into named losses. It reads its hyperparameters from ``ddpgfd_core.config`` and the episode
type from ``ddpgfd_core.envs.episode``, and imports nothing above it (no file, no training loop)."""

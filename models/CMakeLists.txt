# The policy: network, diffusion sampler, trainer, behaviour-cloning baseline, model files.
# May use Eigen and proto/ only.

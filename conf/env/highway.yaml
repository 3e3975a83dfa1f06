# highway-env's highway-fast-v0 through TorchRL's GymEnv: the same D3QN agent on another problem.
# observation=vector (Kinematics, for model=dueling_mlp) or frames (GrayscaleObservation stacked
# by highway, for model=d3qn).
kind: highway
id: highway-fast-v0
observation: vector
frame_size: 64             # [px] frames only
frame_stack: 4             # [frames] frames only, stacked by highway
batch_size: [4]            # [worlds] in a TorchRL SerialEnv
seed: ${seed}
device: cpu
duration: 30               # [s] episode length (1 decision per second)

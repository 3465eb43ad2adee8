# Input, two hidden layers with batch norm between them, output (paper Section IV.A).
name: paper
actor_hidden: [512, 512]
critic_hidden: [512, 512]
batch_norm: true

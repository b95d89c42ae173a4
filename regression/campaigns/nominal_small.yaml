# A dozen nominal doublets in calm air, for the nightly regression (campaigns/nominal_calm.yaml is the full campaign).
name: nominal_small
scenario: ../../campaigns/nominal_calm_base.yaml
samples: 12
seed: 5
dispersions:
  commands.0.size: {uniform: [-15, 15]}
  commands.1.size: {follow: {path: commands.0.size, scale: -1}}
  commands.2.size: {uniform: [-3, 3]}
  commands.3.size: {follow: {path: commands.2.size, scale: -1}}

# The dynamic pick-and-place, with a custom leaf at the end of put-in: wait until the remote lies still.
# Run it from the project root:
#   PYTHONPATH=examples/custom_leaf python -m vlinbt.run --scenario examples/custom_leaf/put_remote_and_settle.yaml
# (or `pip install -e examples/custom_leaf`, which registers the leaf through the entry point instead)
name: put_remote_and_settle
instruction: Put the remote in the box.
domain: ../../vlinbt/domains/office.pddl
plugins: [vlinbt_examples.leaves]
success:
  inside: [remote, box]
scene:
  arms:
    left:  {base: [0.0, 0.35, 0.0], reach: [drawer_left, drawer_middle, desk, box]}
    right: {base: [0.0, -0.35, 0.0], reach: [drawer_middle, drawer_right, desk, box]}
  objects:
    remote: {class: remote, xy: [0.37, -0.15], yaw: 0.3, jitter_xy: 0.02}
    box: {class: box, xy: [0.36, 0.07]}
  cameras:
    overhead: {eye: [0.42, 0.0, 1.25], target: [0.42, 0.0, 0.0]}
    wrist_right: {mount: right, rate_hz: 5.0}
bindings: bindings.yaml

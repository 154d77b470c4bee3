# How each action of vlinbt/domains/office.pddl is carried out. Each binding names the action's parameters and the
# steps of its subtree, with the parameters substituted for $name. Steps are registered leaves (Reach, Gripper,
# CheckGrasp, PullDrawer, CheckDrawer, Inspect, Wait, ...) or templates that expand into leaves (Pick, Place,
# PutIn, OpenDrawer, CloseDrawer: vlinbt/behaviours/templates.py). examples/custom_leaf/bindings.yaml shows a
# binding spelled out leaf by leaf.
bindings:
  open-drawer:
    params: [arm, drawer]
    steps:
      - OpenDrawer: {arm: $arm, drawer: $drawer}
  close-drawer:
    params: [arm, drawer]
    steps:
      - CloseDrawer: {arm: $arm, drawer: $drawer}
  inspect:
    params: [drawer, item]
    steps:
      - Inspect: {drawer: $drawer, item: $item}
  pick:
    params: [arm, item, surface]
    steps:
      - Pick: {arm: $arm, item: $item}
  pick-from-drawer:
    params: [arm, item, drawer]
    steps:
      - Pick: {arm: $arm, item: $item, approach_m: 0.12, drawer: $drawer}
  place:
    params: [arm, item, surface]
    steps:
      - Place: {arm: $arm, item: $item, surface: $surface}
  put-in:
    params: [arm, item, container]
    steps:
      - PutIn: {arm: $arm, item: $item, container: $container}

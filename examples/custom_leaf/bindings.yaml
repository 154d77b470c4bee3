# The office bindings with one change: after releasing the item into the container, wait until it lies
# still (the custom Settle leaf), then leave.
extends: ../../vlinbt/scenarios/bindings/office.yaml
bindings:
  put-in:
    params: [arm, item, container]
    steps:
      - Reach: {arm: $arm, target: {put_in: $container, item: $item, offset: [0.0, 0.0, 0.05]}, tolerance: 0.02, holding: $item, name: above container}
      - Reach: {arm: $arm, target: {put_in: $container, item: $item}, tolerance: 0.012, holding: $item, name: over container}
      - Gripper: {arm: $arm, width: 0.08, release: true, name: release}
      - Settle: {item: $item, still_s: 0.4}
      - Reach: {arm: $arm, target: {lift: 0.10}, tolerance: 0.04, orient_tolerance: 0.3, name: up}
      - Reach: {arm: $arm, target: {park: true}, tolerance: 0.05, orient_tolerance: 0.3, name: park}

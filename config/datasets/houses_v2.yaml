# Version-2 houses (single rectangles, 3-12 rooms): the data of the first stage of the
# shipped GOAL model's history (recipe v2, config/models/imagination_goal_v2.yaml), needed
# to retrain the ablations with the identical recipe (scripts/train_ablations.sh).
#   goal train houses --out data/imagination/houses_v2_train2400 --houses 2400 \
#       --config config/datasets/houses_v2.yaml
house:
  version: 2
  rooms_range: [3, 12]
  m2_per_room: 17.0

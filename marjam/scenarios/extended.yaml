# The paper's extended scenario: three jammers against three Eves with mixed
# motion patterns. Each jammer guards the area one Eve starts in; the
# objective reported for it is the minimum total secrecy rate over the Eves
# (min-max secrecy). Alice's box and the vessel's route are the defaults.
name: extended
seed: 0
jamming: true
alice: {box: {min: [100, 100, 50], max: [200, 200, 70]}, start: random}
bobs:
  - {box: {min: [200, 400, 50], max: [300, 500, 70]}, start: random}   # around (250, 450)
  - {box: {min: [350, 200, 50], max: [450, 300, 70]}, start: random}   # around (400, 250)
  - {box: {min: [250, 50, 50], max: [350, 150, 70]}, start: random}    # around (300, 100)
eves:
  - {pattern: approach, start: [240, 440, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: retreat, start: [400, 250, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: random_walk, start: [300, 100, 60], speed_mps: 1.5, altitude_m: [50, 70]}

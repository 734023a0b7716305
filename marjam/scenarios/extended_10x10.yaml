# 10 jammers against 10 Eves: the extended scenario grown for scale (issue 32). Each
# jammer guards the 100 m x 100 m area one Eve starts in; the Eve patterns cycle through
# approach, retreat and random walk. The first three Eves and jammers are extended's; Alice's box
# and the vessel's route are the defaults. The objective reported is, as on extended, the
# minimum total secrecy rate over the Eves.
name: extended_10x10
seed: 0
jamming: true
alice: {box: {min: [100, 100, 50], max: [200, 200, 70]}, start: random}
bobs:
  - {box: {min: [200, 400, 50], max: [300, 500, 70]}, start: random}   # around (250, 450), as extended's
  - {box: {min: [350, 200, 50], max: [450, 300, 70]}, start: random}   # around (400, 250)
  - {box: {min: [250, 50, 50], max: [350, 150, 70]}, start: random}   # around (300, 100)
  - {box: {min: [30, 370, 50], max: [130, 470, 70]}, start: random}   # around (80, 420)
  - {box: {min: [400, 430, 50], max: [500, 530, 70]}, start: random}   # around (450, 480)
  - {box: {min: [10, 200, 50], max: [110, 300, 70]}, start: random}   # around (60, 250)
  - {box: {min: [100, 510, 50], max: [200, 610, 70]}, start: random}   # around (150, 560)
  - {box: {min: [410, 50, 50], max: [510, 150, 70]}, start: random}   # around (460, 100)
  - {box: {min: [280, 510, 50], max: [380, 610, 70]}, start: random}   # around (330, 560)
  - {box: {min: [0, 10, 50], max: [100, 110, 70]}, start: random}   # around (40, 60)
eves:
  - {pattern: approach, start: [240, 440, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: retreat, start: [400, 250, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: random_walk, start: [300, 100, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: approach, start: [80, 420, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: retreat, start: [450, 480, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: random_walk, start: [60, 250, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: approach, start: [150, 560, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: retreat, start: [460, 100, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: random_walk, start: [330, 560, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: approach, start: [40, 60, 60], speed_mps: 1.5, altitude_m: [50, 70]}

# 5 jammers against 5 Eves: the extended scenario grown for scale (issue 32). Each
# jammer guards the 100 m x 100 m area one Eve starts in; the Eve patterns cycle through
# approach, retreat and random walk. The first three Eves and jammers are extended's; Alice's box
# and the vessel's route are the defaults. The objective reported is, as on extended, the
# minimum total secrecy rate over the Eves.
name: extended_5x5
seed: 0
jamming: true
alice: {box: {min: [100, 100, 50], max: [200, 200, 70]}, start: random}
bobs:
  - {box: {min: [200, 400, 50], max: [300, 500, 70]}, start: random}   # around (250, 450), as extended's
  - {box: {min: [350, 200, 50], max: [450, 300, 70]}, start: random}   # around (400, 250)
  - {box: {min: [250, 50, 50], max: [350, 150, 70]}, start: random}   # around (300, 100)
  - {box: {min: [30, 370, 50], max: [130, 470, 70]}, start: random}   # around (80, 420)
  - {box: {min: [400, 430, 50], max: [500, 530, 70]}, start: random}   # around (450, 480)
eves:
  - {pattern: approach, start: [240, 440, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: retreat, start: [400, 250, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: random_walk, start: [300, 100, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: approach, start: [80, 420, 60], speed_mps: 1.5, altitude_m: [50, 70]}
  - {pattern: retreat, start: [450, 480, 60], speed_mps: 1.5, altitude_m: [50, 70]}

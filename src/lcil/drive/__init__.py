"""Drive from any sentence: `lcil drive`, `lcil serve` and the paraphrase measurement.

| module | what |
|---|---|
| `intent` | which behaviour a sentence most likely asks for, and a start consistent with it |
| `episode` | `drive(policy, sentence)`: one closed-loop episode and the verifier's verdict, in words |
| `animate` | the episode as a GIF (instruction and step on every frame) and a PNG still of the path |
| `paraphrases` | the shipped hand-written paraphrases and closed-loop success on them |
| `server` | `lcil serve`: a local web page to type an instruction and watch the car |

It sits just below the command line: it uses the policy, the evaluation, the pictures
and the world, and nothing below imports it.
"""

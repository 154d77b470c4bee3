# Lexicon of the rule-based interpreter (vlinbt/vlin/rule_based.py).
# Quote YAML 1.1 booleans ("on", "off", "yes", "no"): unquoted they load as true/false.
# Phrases are matched longest first, on lower-cased words; a word that matches nothing here and is not
# an object name in the scene is an error. The words of the object classes (and where "find my X" puts
# one) are the catalogue's (vlinbt/perception/catalogue.yaml and a scenario's catalogue:), merged in by
# Lexicon.with_catalogue; `objects` here names the furniture, which is no catalogue class. Every section
# but `plurals`, `absent`, `relations` and `instruments` is required.

objects:
  desk: [desk, table, desktop, work desk, tabletop, table top, desk surface]
  drawer: [drawer, cabinet drawer]

# Things no catalogue class is: naming one gives "not in this scene" (a catalogue's words take precedence).
absent:
  keyboard: [keyboard]
  cup: [cup, mug, coffee cup]
  phone: [phone, mobile, smartphone, cell phone]
  pen: [pen, pencil]
  book: [book, notebook]
  laptop: [laptop]
  monitor: [monitor, screen, display]

# Every object of a class at once ("close the drawers"). As a destination they are ambiguous.
plurals:
  drawer: [drawers, all drawers, all the drawers, all of the drawers, every drawer, each drawer, both drawers,
           cabinet drawers]

# Words that pick one object of a class by its name ("left drawer" -> the drawer named drawer_left), or,
# among objects whose names carry no qualifier, by where they are seen (left = furthest towards +y). ("left drawer" -> the drawer named drawer_left).
qualifiers:
  left: [left, leftmost, first]
  middle: [middle, center, centre, central, second]
  right: [right, rightmost, third, last]

# Mentions of the robot's own parts; allowed in an instruction, not part of the goal. A qualified one
# ("the left arm") is refused: a goal says what must hold at the end, not which arm does it.
robot: [arm, arms, hand, gripper, robot, robot arm]

verbs:
  find: [find, found, finding, locate, located, locating, search, search for, look for, look, seek, hunt for,
         track down, lost, missing, where]
  move: [put, place, bring, move, get, fetch, take, set, drop, store, carry, pick, pick up, grab, stow,
         tidy, tidy up, give, hand me, return, deliver, transfer, lay, pop, stick, leave, goes, go, belongs,
         pack, clean up, keep, throw]
  open: [open, pull out, pull open, slide out]
  close: [close, shut, push in, push shut, slide in]

prepositions:
  in: [in, into, inside, in to, inside of, within]
  "on": ["on", onto, on to, upon, on top of, atop, over]
  to: [to, towards, toward, over to, back to, back on, back in, back into, at]
  from: [from, out of, "off", off of, out]

pronouns: [it, that, this, this one, that one, them]

# Spatial relations the office domain has no predicate for, and places that name no scene object
# ("here", "there"). Naming one refuses the instruction (with the relations a goal can use) instead of
# reading it as "in" or "on" or dropping it.
relations: [next to, beside, besides, near, nearby, near to, close to, by, alongside, under, underneath,
            below, beneath, behind, in front of, above, between, against, left of, right of, across from,
            opposite, facing, in between, around, here, there, over here, over there]

# "with the left arm", "using the right hand": allowed before the robot's own parts only; "with the mouse"
# is a relation the domain cannot express.
instruments: [with, using, use, by means of]

# Clause separators.
separators: [and, then, and then, after that, afterwards, next, also]

# Function words: articles, pronouns for the speaker and listener, politeness, auxiliaries, and the
# subordinators of "... when you find it" / "once you have found it" (the find clause adds no goal of its
# own; the item's goal comes from the rest of the instruction). Apostrophes are dropped before matching
# ("can't" -> cant). Negations are deliberately absent: "don't put the remote in the box" must be an error,
# not the opposite goal.
fillers: [the, a, an, my, me, our, your, its, please, pls, kindly, could, can, would, will, you, u, i,
          we, need, want, wanted, like, for, is, are, was, be, been, has, have, had, do, does, did,
          up, down, away, now, again, somewhere, back, one, some, just, quickly, thanks,
          thank, hey, hi, ok, okay, so, if, mind, im, think, probably, might, maybe, which, should, must,
          wheres, what, let, lets, try, already, finally, too, of, sure, make,
          all, gone, went, seem, seems, cant, see, whats, belong, ive,
          when, whenever, once, after, as soon as, wherever, as, youve, youre, youll]

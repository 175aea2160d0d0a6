"""The verdict: is an image one that OpenGL 2.1 allows for a scene, and if not, why?

Below the tools and the peers, and importing none of them:

* :mod:`.judge`: the one judge (the share within the tolerance away from edges, the
  regions that survive erosion, the bias), for images, lit vertices and peers alike;
* :mod:`.envelope`: the conformance envelope, the set of images the specification allows;
* :mod:`.passes`: a mistaken image as a recipe over the reference's own samples;
* :mod:`.catalogue`: the one registry of the classic mistakes;
* :mod:`.diagnose`: which entry (or pair) explains the image, and what is left;
* :mod:`.terms`: the least-squares split of the difference onto the equation's terms;
* :mod:`.verdict`: all of it as typed, frozen records, with no words
  (:mod:`refshade.tools.words` says them; :func:`refshade.check_image` is the door).
"""

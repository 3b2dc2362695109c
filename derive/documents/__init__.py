"""The equations documents of a derived model: what `derive.emit_latex` prints, and how.

``numeric``     the model with the robot file's numbers substituted, in a canonical form
``trig``        the shortest printed form of a trigonometric coefficient (over ``angles``,
                the chain's absolute angles)
``format``      numbers and symbols in LaTeX
``layout``      sums of terms grouped by parameter and broken into lines
``blocks``      the document model (headings, prose, equations, tables)
``context``     what the sections share; one entry printed, or named as too long
``sections``    the sections, from the title to the runtime parameters
``render_tex``  the blocks as a stand-alone LaTeX article
``render_md``   the blocks as GitHub-flavoured Markdown
"""

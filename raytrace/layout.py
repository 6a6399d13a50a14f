"""Row layouts of the flat arrays shared by scene/build.py (writer) and tracer/ (reader)."""

# camera array
C_ORIGIN, C_FORWARD, C_RIGHT, C_UP = 0, 3, 6, 9
C_TAN_HALF, C_ASPECT, C_PROJECTION, C_ORTHO_HALF, C_NEAR, C_FAR = 12, 13, 14, 15, 16, 17
CAMERA_WIDTH = 18

# material row (per surface): ambient, diffuse, specular, shininess, front sign
M_AMBIENT, M_DIFFUSE, M_SPECULAR, M_SHININESS, M_FRONT = 0, 1, 2, 3, 4
MATERIAL_WIDTH = 5

# colour row (per traced factor): front colour, back colour
K_FRONT, K_BACK = 0, 3
COLOR_WIDTH = 6

# light kinds; light row: vector (position or direction), rgb * intensity, shadows flag
L_POINT, L_DIRECTIONAL, L_AMBIENT = 0, 1, 2
LIGHT_WIDTH = 7

# clip kinds; clip row: box (x0, y0, z0, x1, y1, z1) or sphere (cx, cy, cz, r, 0, 0)
CLIP_NONE, CLIP_BOX, CLIP_SPHERE = 0, 1, 2
CLIP_WIDTH = 6

# shading modes of patch surfaces (analysis views)
SHADE_PHONG, SHADE_ZEBRA, SHADE_ISOPHOTES, SHADE_GAUSSIAN, SHADE_MEAN = 0, 1, 2, 3, 4
SHADE_SECTION = 5  # a section plane coloured by the sign of its function, zero curve drawn
SHADING_MODES = {"phong": SHADE_PHONG, "zebra": SHADE_ZEBRA, "isophotes": SHADE_ISOPHOTES,
                 "gaussian": SHADE_GAUSSIAN, "mean": SHADE_MEAN, "section": SHADE_SECTION,
                 "isolines": SHADE_PHONG}  # (isolines: Phong, the lines drawn over it)

# surface kinds (per surface): a surface f = 0, a solid region (a boolean tree of f < 0), or a
# surface f = 0 cut out by a boolean tree (clip = { condition }: the part where the tree holds)
SURF_SURFACE, SURF_REGION, SURF_CUTOUT = 0, 1, 2
# a region's boolean tree in postfix: (opcode, leaf index or 0) rows
R_LEAF, R_NOT, R_AND, R_OR, R_XOR = 0, 1, 2, 3, 4

# hull mesh: every sub-patch's box is 12 triangles, box k's are rows 12 k .. 12 k + 11 (the walk
# turns Embree's primitive id back into a box by this)
TRIANGLES_PER_BOX = 12

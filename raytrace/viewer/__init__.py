"""``raytrace view``: a scene in the browser, orbited, panned and zoomed with the mouse and
re-rendered by the exact tracer (coarse while dragging, full size when still).

``controls.py`` maps the page's named values to a scene, ``session.py`` loads, reloads,
renders and saves a scene file, ``app.py`` is the web application and its localhost server,
``static/`` the page (plain HTML and JavaScript). Needs ``raytrace[view]``.
"""

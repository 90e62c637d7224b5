"""`colmar view`: an interactive browser viewer (viser) of scenes, saved episodes, 3DGS fits and
evaluation jobs.

    targets.py         what a PATH is (episode, reconstruction, job, scene)
    data.py            reading those folders into arrays, without viser
    geometry.py        camera poses and Gaussians in viser's terms
    palette.py         agent, PSNR and depth colours
    episode_scene.py   one episode: trajectories, frustums, the step slider, the clicked view
    splat_scene.py     one fit: the splats and its test cameras coloured by PSNR
    app.py             the page of a target, the server, its URL and its stop
    browser.py         the page in headless Chromium via Playwright (the browser test, the docs figure)

viser is the optional `view` extra; only app.py and the *_scene modules import it.
"""

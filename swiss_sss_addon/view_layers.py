"""Which view layers are the artist's and which render (our companion view layers of exact specular
passes left out): what the passes, the prepass, the light groups and the compositor iterate."""
from ..core.contract import SPECULAR_VIEW_LAYER_KEY


def is_specular_companion(view_layer):
    """Whether ``view_layer`` is the companion of exact specular passes (ours, not the artist's)."""
    return view_layer.get(SPECULAR_VIEW_LAYER_KEY) is not None


def main_view_layers(scene):
    """The scene's view layers without our companions."""
    return [v for v in scene.view_layers if not is_specular_companion(v)]


def rendered_view_layers(scene):
    """The view layers a render of ``scene`` renders that are the artist's (``use`` on), in the
    scene's order; the first view layer when none is on."""
    main = main_view_layers(scene)
    return [v for v in main if v.use] or main[:1]

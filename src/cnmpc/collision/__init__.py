"""The robot's own shape: collision spheres on its links and self-collision pairs.

Modules (imported on their own: RobotModel imports this package):

* :mod:`.sphere`: :class:`CollisionSphere`, :class:`CollisionModel` (on ``RobotModel.collision``)
* :mod:`.geometry`, :mod:`.shapes`: a URDF's collision geometry in our link frames
* :mod:`.fit`: spheres covering a link's geometry; :mod:`.cache`: kept on disk
* :mod:`.srdf`, :mod:`.pairs`: which sphere pairs are checked
* :mod:`.build`: all of it for a URDF; :mod:`.handmade`: the LWR IV and box platforms;
  :mod:`.mobile`: an arm on a platform; :mod:`.data`: spheres from plain data
* :mod:`.reference`: self distances on the URDF meshes with coal, the independent check
"""

from cnmpc.collision.sphere import CollisionModel, CollisionSphere

__all__ = ["CollisionModel", "CollisionSphere"]

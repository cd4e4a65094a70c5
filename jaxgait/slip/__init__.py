"""The spring-loaded inverted pendulum (SLIP) runner (Seyfarth et al. 2002): the third
built-in model, written on the public gait API only (:mod:`jaxgait.slip._model` is the
example of a user's own model).  ``jaxgait cycle --model slip`` on the command line."""
from ._model import OPTIONS as OPTIONS
from ._model import STANCE as STANCE
from ._model import SlipModel as SlipModel
from ._model import SlipParams as SlipParams
from ._model import SlipStatus as SlipStatus

__all__ = ["OPTIONS", "STANCE", "SlipModel", "SlipParams", "SlipStatus"]

import logging
import warnings

warnings.filterwarnings("ignore")
logging.disable(logging.WARNING)

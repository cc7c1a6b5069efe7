"""Applications of the libraries and the service, ordered ``api`` < ``fvm`` < ``scenes`` <
``studies`` < the dispatcher ``cli`` (``main``, the ``grainheat`` command)."""
